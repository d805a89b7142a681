//! Traversal: rays and hits as the GPU stores them, the GPU kernel launches, the CPU mirror of the
//! kernel and its intersectors, and a brute-force float64 reference.

mod cpu;
mod gpu;
mod intersect;
pub mod io;
pub mod raygen;
mod reference;

pub use cpu::{
    trace_cpu, trace_cpu_all, trace_cpu_irregular, trace_cpu_structure, trace_cpu_structure_all,
    trace_cpu_structure_into, trace_cpu_structure_work, trace_cpu_two_level, CpuStructure, Query,
    Work,
};
pub use gpu::{Accel, TraceJob, TraceMode, TraceOptions, TraceResult, Tracer};
pub use intersect::{intersect, intersect_mt, intersect_watertight, Intersector, RaySetup};
pub use reference::{
    all_hits_f64, brute_force_f64, intersect_f64, plane_crossing_f64, PlaneCrossing, RefHit,
};

pub use crate::ray::{Hit, Ray, MISS, OCCLUDED};
