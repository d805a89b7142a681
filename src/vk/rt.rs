//! The driver's ray-tracing pipeline, for the `khr-rt` peer: bottom- and top-level acceleration
//! structures built by the driver from the scene's own vertex and index buffers, a
//! ray-generation / miss / closest-hit pipeline with its shader binding table, and timed launches.
//! Everything is recorded with explicit barriers and timestamps, like the grid stages.

use super::kernel::{push_layouts, Modules, PipelineObjects};
use super::{Buffer, Context, MemoryKind, Recorder};
use anyhow::{bail, Context as _, Result};
use ash::vk;
use std::ffi::CStr;
use std::sync::Arc;

/// Device extensions the peer needs (deferred host operations is required by the acceleration
/// structure extension even though every build here is on the device).
pub(crate) const RT_EXTENSIONS: [&CStr; 3] = [
    ash::khr::acceleration_structure::NAME,
    ash::khr::ray_tracing_pipeline::NAME,
    ash::khr::deferred_host_operations::NAME,
];

/// The feature structs enabled with ray tracing.
#[derive(Default)]
pub(crate) struct RtFeatures {
    accel: vk::PhysicalDeviceAccelerationStructureFeaturesKHR<'static>,
    pipe: vk::PhysicalDeviceRayTracingPipelineFeaturesKHR<'static>,
}

impl RtFeatures {
    pub(crate) fn chain<'a>(
        &'a mut self,
        info: vk::DeviceCreateInfo<'a>,
    ) -> vk::DeviceCreateInfo<'a> {
        self.accel = self.accel.acceleration_structure(true);
        self.pipe = self.pipe.ray_tracing_pipeline(true);
        info.push_next(&mut self.accel).push_next(&mut self.pipe)
    }
}

/// Entry points and limits of the two extensions.
pub(crate) struct RtFns {
    accel: ash::khr::acceleration_structure::Device,
    pipe: ash::khr::ray_tracing_pipeline::Device,
    handle_size: u32,
    handle_alignment: u32,
    base_alignment: u32,
    max_dispatch: u32,
    scratch_alignment: u32,
}

impl RtFns {
    pub(crate) fn new(
        instance: &ash::Instance,
        pdev: vk::PhysicalDevice,
        device: &ash::Device,
    ) -> RtFns {
        let mut pp = vk::PhysicalDeviceRayTracingPipelinePropertiesKHR::default();
        let mut ap = vk::PhysicalDeviceAccelerationStructurePropertiesKHR::default();
        let mut p2 = vk::PhysicalDeviceProperties2::default()
            .push_next(&mut pp)
            .push_next(&mut ap);
        // SAFETY: `pdev` belongs to the live instance; the properties structure outlives the call.
        unsafe { instance.get_physical_device_properties2(pdev, &mut p2) };
        RtFns {
            accel: ash::khr::acceleration_structure::Device::new(instance, device),
            pipe: ash::khr::ray_tracing_pipeline::Device::new(instance, device),
            handle_size: pp.shader_group_handle_size,
            handle_alignment: pp.shader_group_handle_alignment.max(1),
            base_alignment: pp.shader_group_base_alignment.max(1),
            max_dispatch: pp.max_ray_dispatch_invocation_count,
            scratch_alignment: ap
                .min_acceleration_structure_scratch_offset_alignment
                .max(1),
        }
    }
}

/// One acceleration structure and the buffer that holds it.
struct Accel {
    shared: Arc<super::context::Shared>,
    raw: vk::AccelerationStructureKHR,
    address: vk::DeviceAddress,
    buffer: Buffer,
}

impl Drop for Accel {
    fn drop(&mut self) {
        if let Some(rt) = &self.shared.rt {
            // SAFETY: no pending work uses the structure (submissions are waited for); it was created on this device.
            unsafe { rt.accel.destroy_acceleration_structure(self.raw, None) };
        }
    }
}

/// The driver's acceleration structures over one scene: one bottom level holding every triangle
/// (triangle ids are its primitive ids), one top level with a single identity instance.
pub struct RtScene {
    blas: Accel,
    tlas: Accel,
    /// Each level's scratch buffer and its aligned address, kept for rebuilds.
    scratch: [(Buffer, vk::DeviceAddress); 2],
    _instances: Buffer,
    inputs: RtInputs,
    /// GPU time of the bottom-level build, the top-level build, and both.
    pub blas_ms: f64,
    pub tlas_ms: f64,
    pub build_ms: f64,
}

impl RtScene {
    /// Bytes of both structures as the driver sized them.
    pub fn memory_bytes(&self) -> u64 {
        self.blas.buffer.size + self.tlas.buffer.size
    }
}

/// What both levels are built from: device addresses of the scene's buffers and the instance.
#[derive(Clone, Copy)]
struct RtInputs {
    verts: vk::DeviceAddress,
    indices: vk::DeviceAddress,
    vertices: u32,
    triangles: u32,
    instances: vk::DeviceAddress,
    flags: vk::BuildAccelerationStructureFlagsKHR,
}

impl RtInputs {
    fn blas_geometry(&self) -> [vk::AccelerationStructureGeometryKHR<'static>; 1] {
        let tri = vk::AccelerationStructureGeometryTrianglesDataKHR::default()
            .vertex_format(vk::Format::R32G32B32_SFLOAT)
            .vertex_data(vk::DeviceOrHostAddressConstKHR {
                device_address: self.verts,
            })
            .vertex_stride(12)
            .max_vertex(self.vertices - 1)
            .index_type(vk::IndexType::UINT32)
            .index_data(vk::DeviceOrHostAddressConstKHR {
                device_address: self.indices,
            });
        [vk::AccelerationStructureGeometryKHR::default()
            .geometry_type(vk::GeometryTypeKHR::TRIANGLES)
            .geometry(vk::AccelerationStructureGeometryDataKHR { triangles: tri })
            .flags(vk::GeometryFlagsKHR::OPAQUE)]
    }

    fn tlas_geometry(&self) -> [vk::AccelerationStructureGeometryKHR<'static>; 1] {
        let inst = vk::AccelerationStructureGeometryInstancesDataKHR::default()
            .array_of_pointers(false)
            .data(vk::DeviceOrHostAddressConstKHR {
                device_address: self.instances,
            });
        [vk::AccelerationStructureGeometryKHR::default()
            .geometry_type(vk::GeometryTypeKHR::INSTANCES)
            .geometry(vk::AccelerationStructureGeometryDataKHR { instances: inst })
            .flags(vk::GeometryFlagsKHR::OPAQUE)]
    }
}

/// A ray-generation / miss / closest-hit pipeline and its shader binding table.
pub struct RtPipeline {
    objects: PipelineObjects,
    sbt: Buffer,
    regions: [vk::StridedDeviceAddressRegionKHR; 3],
}

/// The shaders of a ray-tracing pipeline, chosen by its user: SPIR-V of each stage and the
/// ray-generation shader's specialization constants (ids 0, 1, ...).
pub struct RtShaders {
    pub name: &'static str,
    pub raygen: &'static [u8],
    pub miss: &'static [u8],
    pub closest_hit: &'static [u8],
    pub raygen_spec: Vec<u32>,
}

const AS_BUILD: vk::PipelineStageFlags = vk::PipelineStageFlags::ACCELERATION_STRUCTURE_BUILD_KHR;
const RT_SHADER: vk::PipelineStageFlags = vk::PipelineStageFlags::RAY_TRACING_SHADER_KHR;

fn align_up(v: u64, a: u64) -> u64 {
    v.div_ceil(a) * a
}

impl Context {
    /// Why the `khr-rt` peer cannot run on this context, if it cannot.
    pub fn ray_tracing_unavailable(&self) -> Option<String> {
        if self.shared.rt.is_some() {
            None
        } else if self.info.ray_tracing {
            Some(format!(
                "ray tracing was not enabled on the context for '{}'",
                self.info.name
            ))
        } else {
            Some(format!(
                "'{}' does not expose VK_KHR_ray_tracing_pipeline and VK_KHR_acceleration_structure",
                self.info.name
            ))
        }
    }

    fn rt(&self) -> Result<&RtFns> {
        match &self.shared.rt {
            Some(rt) => Ok(rt),
            None => bail!("{}", self.ray_tracing_unavailable().unwrap_or_default()),
        }
    }

    /// An acceleration structure sized for `geom` with `count` primitives, and its scratch buffer.
    fn new_accel(
        &self,
        name: &str,
        ty: vk::AccelerationStructureTypeKHR,
        geom: &[vk::AccelerationStructureGeometryKHR],
        count: u32,
        flags: vk::BuildAccelerationStructureFlagsKHR,
    ) -> Result<(Accel, Buffer, vk::DeviceAddress)> {
        let rt = self.rt()?;
        let info = vk::AccelerationStructureBuildGeometryInfoKHR::default()
            .ty(ty)
            .flags(flags)
            .mode(vk::BuildAccelerationStructureModeKHR::BUILD)
            .geometries(geom);
        let mut sizes = vk::AccelerationStructureBuildSizesInfoKHR::default();
        // SAFETY: `info` and its geometry outlive the call; the size query only reads them.
        unsafe {
            rt.accel.get_acceleration_structure_build_sizes(
                vk::AccelerationStructureBuildTypeKHR::DEVICE,
                &info,
                &[count],
                &mut sizes,
            )
        };
        let buffer = self.buffer_with(
            name,
            sizes.acceleration_structure_size,
            MemoryKind::Device,
            vk::BufferUsageFlags::ACCELERATION_STRUCTURE_STORAGE_KHR,
        )?;
        // SAFETY: the backing buffer was created with acceleration-structure storage usage and the queried size.
        let raw = unsafe {
            rt.accel.create_acceleration_structure(
                &vk::AccelerationStructureCreateInfoKHR::default()
                    .buffer(buffer.raw)
                    .size(sizes.acceleration_structure_size)
                    .ty(ty),
                None,
            )
        }
        .with_context(|| format!("creating acceleration structure '{name}'"))?;
        // SAFETY: `raw` was just created on this device.
        let address = unsafe {
            rt.accel.get_acceleration_structure_device_address(
                &vk::AccelerationStructureDeviceAddressInfoKHR::default()
                    .acceleration_structure(raw),
            )
        };
        let accel = Accel {
            shared: self.shared.clone(),
            raw,
            address,
            buffer,
        };
        // Scratch addresses must be aligned beyond what the allocator promises: over-allocate.
        let align = rt.scratch_alignment as u64;
        let scratch = self.buffer(
            &format!("{name} (scratch)"),
            sizes.build_scratch_size + align,
            MemoryKind::Device,
        )?;
        let scratch_addr = align_up(scratch.device_address(), align);
        Ok((accel, scratch, scratch_addr))
    }

    /// Builds both levels over `triangles` triangles of `indices` into `verts` (tightly packed
    /// float32 xyz and uint32 triples, as [`crate::grid::GpuScene`] holds them), timing each level.
    /// `fast_build` asks the driver for `PREFER_FAST_BUILD` instead of `PREFER_FAST_TRACE`.
    pub fn build_rt_scene(
        &self,
        verts: &Buffer,
        vertices: u32,
        indices: &Buffer,
        triangles: u32,
        fast_build: bool,
    ) -> Result<RtScene> {
        let flags = if fast_build {
            vk::BuildAccelerationStructureFlagsKHR::PREFER_FAST_BUILD
        } else {
            vk::BuildAccelerationStructureFlagsKHR::PREFER_FAST_TRACE
        };
        if triangles == 0 || vertices == 0 {
            bail!("the driver's acceleration structure needs at least one triangle");
        }
        let inputs = RtInputs {
            verts: verts.device_address(),
            indices: indices.device_address(),
            vertices,
            triangles,
            instances: 0,
            flags,
        };
        let (blas, blas_scratch, blas_scratch_addr) = self.new_accel(
            "bottom-level acceleration structure",
            vk::AccelerationStructureTypeKHR::BOTTOM_LEVEL,
            &inputs.blas_geometry(),
            triangles,
            flags,
        )?;
        // VkAccelerationStructureInstanceKHR: a 3x4 row-major transform, then
        // customIndex:24 | mask:8, sbtOffset:24 | flags:8, and the bottom level's address.
        let mut instance = Vec::with_capacity(64);
        for row in [
            [1.0f32, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ] {
            for v in row {
                instance.extend_from_slice(&v.to_le_bytes());
            }
        }
        instance.extend_from_slice(&(0xffu32 << 24).to_le_bytes());
        let cull_off = vk::GeometryInstanceFlagsKHR::TRIANGLE_FACING_CULL_DISABLE.as_raw();
        instance.extend_from_slice(&(cull_off << 24).to_le_bytes());
        instance.extend_from_slice(&blas.address.to_le_bytes());
        let instances = self.upload("top-level instance", &instance)?;
        let inputs = RtInputs {
            instances: instances.device_address(),
            ..inputs
        };
        let (tlas, tlas_scratch, tlas_scratch_addr) = self.new_accel(
            "top-level acceleration structure",
            vk::AccelerationStructureTypeKHR::TOP_LEVEL,
            &inputs.tlas_geometry(),
            1,
            flags,
        )?;
        let mut scene = RtScene {
            blas,
            tlas,
            scratch: [
                (blas_scratch, blas_scratch_addr),
                (tlas_scratch, tlas_scratch_addr),
            ],
            _instances: instances,
            inputs,
            blas_ms: 0.0,
            tlas_ms: 0.0,
            build_ms: 0.0,
        };
        self.rebuild_rt_scene(&mut scene)?;
        Ok(scene)
    }

    /// Builds both levels again into the structures and scratch memory they already have (what a
    /// renderer does per frame), timing each level; nothing is allocated.
    pub fn rebuild_rt_scene(&self, scene: &mut RtScene) -> Result<()> {
        let rt = self.rt()?;
        let inputs = scene.inputs;
        let timer = self.timer(3)?;
        let mut rec = self.recorder()?;
        rec.reset_timer(&timer);
        // The inputs came from transfers; an earlier build or trace may still touch the structures.
        rec.memory_barrier(
            (
                vk::PipelineStageFlags::TRANSFER
                    | vk::PipelineStageFlags::COMPUTE_SHADER
                    | RT_SHADER
                    | AS_BUILD,
                vk::AccessFlags::TRANSFER_WRITE
                    | vk::AccessFlags::SHADER_WRITE
                    | vk::AccessFlags::ACCELERATION_STRUCTURE_WRITE_KHR,
            ),
            (
                AS_BUILD,
                vk::AccessFlags::SHADER_READ
                    | vk::AccessFlags::ACCELERATION_STRUCTURE_READ_KHR
                    | vk::AccessFlags::ACCELERATION_STRUCTURE_WRITE_KHR,
            ),
        );
        rec.timestamp(&timer, 0);
        let build = |rec: &mut Recorder<'_>,
                     ty,
                     geom: &[vk::AccelerationStructureGeometryKHR],
                     dst: &Accel,
                     scratch,
                     count| {
            let info = vk::AccelerationStructureBuildGeometryInfoKHR::default()
                .ty(ty)
                .flags(inputs.flags)
                .mode(vk::BuildAccelerationStructureModeKHR::BUILD)
                .geometries(geom)
                .dst_acceleration_structure(dst.raw)
                .scratch_data(vk::DeviceOrHostAddressKHR {
                    device_address: scratch,
                });
            let range =
                [vk::AccelerationStructureBuildRangeInfoKHR::default().primitive_count(count)];
            // SAFETY: source, destination and scratch are live and sized by the build-size query; recording state.
            unsafe {
                rt.accel
                    .cmd_build_acceleration_structures(rec.cb, &[info], &[&range])
            };
        };
        build(
            &mut rec,
            vk::AccelerationStructureTypeKHR::BOTTOM_LEVEL,
            &inputs.blas_geometry(),
            &scene.blas,
            scene.scratch[0].1,
            inputs.triangles,
        );
        rec.memory_barrier(
            (AS_BUILD, vk::AccessFlags::ACCELERATION_STRUCTURE_WRITE_KHR),
            (AS_BUILD, vk::AccessFlags::ACCELERATION_STRUCTURE_READ_KHR),
        );
        rec.timestamp(&timer, 1);
        build(
            &mut rec,
            vk::AccelerationStructureTypeKHR::TOP_LEVEL,
            &inputs.tlas_geometry(),
            &scene.tlas,
            scene.scratch[1].1,
            1,
        );
        rec.memory_barrier(
            (AS_BUILD, vk::AccessFlags::ACCELERATION_STRUCTURE_WRITE_KHR),
            (RT_SHADER, vk::AccessFlags::ACCELERATION_STRUCTURE_READ_KHR),
        );
        rec.timestamp(&timer, 2);
        rec.submit_and_wait()
            .context("building the driver's acceleration structures")?;
        let ms = timer.elapsed_ms(&[(0, 1), (1, 2), (0, 2)])?;
        scene.blas_ms = ms[0];
        scene.tlas_ms = ms[1];
        scene.build_ms = ms[2];
        Ok(())
    }

    /// A ray-generation / miss / closest-hit pipeline from `shaders`, over a top-level structure
    /// and a RAYS and a HITS buffer (bindings 0, 1, 2), with its shader binding table.
    pub fn rt_pipeline(&self, shaders: &RtShaders) -> Result<RtPipeline> {
        let rt = self.rt()?;
        let dev = &self.shared.device;
        let rgen_stage = vk::ShaderStageFlags::RAYGEN_KHR;
        // One region per group, each starting on the base alignment; the table's own address is
        // aligned by starting at the first aligned byte of an over-allocated buffer.
        let handle = rt.handle_size as u64;
        let stride = align_up(handle, rt.handle_alignment as u64);
        let base = rt.base_alignment as u64;
        let region_size = align_up(stride, base);
        let mut table = vec![0u8; (3 * region_size + base) as usize];
        let sbt = self.buffer_with(
            "shader binding table",
            table.len() as u64,
            MemoryKind::Device,
            vk::BufferUsageFlags::SHADER_BINDING_TABLE_KHR,
        )?;
        let objects = push_layouts(
            &self.shared,
            &[
                vk::DescriptorType::ACCELERATION_STRUCTURE_KHR,
                vk::DescriptorType::STORAGE_BUFFER,
                vk::DescriptorType::STORAGE_BUFFER,
            ],
            rgen_stage,
            8,
        )?;
        let layout = objects.layout;
        // From here on `out` owns every object, so an error below still frees them.
        let mut out = RtPipeline {
            objects,
            sbt,
            regions: [vk::StridedDeviceAddressRegionKHR::default(); 3],
        };
        let sources = [
            (shaders.raygen, rgen_stage),
            (shaders.miss, vk::ShaderStageFlags::MISS_KHR),
            (shaders.closest_hit, vk::ShaderStageFlags::CLOSEST_HIT_KHR),
        ];
        let mut modules = Modules::new(dev);
        for (spirv, _) in &sources {
            modules.add(spirv, shaders.name)?;
        }
        let spec_entries: Vec<_> = (0..shaders.raygen_spec.len() as u32)
            .map(|i| vk::SpecializationMapEntry {
                constant_id: i,
                offset: 4 * i,
                size: 4,
            })
            .collect();
        let spec_data: Vec<u8> = shaders
            .raygen_spec
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let spec = vk::SpecializationInfo::default()
            .map_entries(&spec_entries)
            .data(&spec_data);
        let stages: Vec<_> = sources
            .iter()
            .zip(&modules.list)
            .enumerate()
            .map(|(i, ((_, stage), m))| {
                let s = vk::PipelineShaderStageCreateInfo::default()
                    .stage(*stage)
                    .module(*m)
                    .name(c"main");
                if i == 0 {
                    s.specialization_info(&spec)
                } else {
                    s
                }
            })
            .collect();
        let general = |i: u32| {
            vk::RayTracingShaderGroupCreateInfoKHR::default()
                .ty(vk::RayTracingShaderGroupTypeKHR::GENERAL)
                .general_shader(i)
                .closest_hit_shader(vk::SHADER_UNUSED_KHR)
                .any_hit_shader(vk::SHADER_UNUSED_KHR)
                .intersection_shader(vk::SHADER_UNUSED_KHR)
        };
        let groups = [
            general(0),
            general(1),
            vk::RayTracingShaderGroupCreateInfoKHR::default()
                .ty(vk::RayTracingShaderGroupTypeKHR::TRIANGLES_HIT_GROUP)
                .general_shader(vk::SHADER_UNUSED_KHR)
                .closest_hit_shader(2)
                .any_hit_shader(vk::SHADER_UNUSED_KHR)
                .intersection_shader(vk::SHADER_UNUSED_KHR),
        ];
        let info = vk::RayTracingPipelineCreateInfoKHR::default()
            .stages(&stages)
            .groups(&groups)
            .max_pipeline_ray_recursion_depth(1)
            .layout(layout);
        // SAFETY: stages, groups and layout outlive the call; ray tracing is enabled on this device.
        let created = unsafe {
            rt.pipe.create_ray_tracing_pipelines(
                vk::DeferredOperationKHR::null(),
                vk::PipelineCache::null(),
                &[info],
                None,
            )
        };
        out.objects.pipeline = match created {
            Ok(p) => p[0],
            Err((_, e)) => bail!("creating the ray-tracing pipeline: {e}"),
        };
        drop(modules);
        // SAFETY: `pipeline` was just created with 3 groups, and the output holds 3 handles of the queried size.
        let handles = unsafe {
            rt.pipe.get_ray_tracing_shader_group_handles(
                out.objects.pipeline,
                0,
                3,
                3 * handle as usize,
            )
        }
        .context("reading shader group handles")?;
        let start = align_up(out.sbt.device_address(), base) - out.sbt.device_address();
        for g in 0..3u64 {
            let at = (start + g * region_size) as usize;
            table[at..at + handle as usize]
                .copy_from_slice(&handles[(g * handle) as usize..((g + 1) * handle) as usize]);
        }
        let staging = {
            let mut s = self.buffer(
                "shader binding table (staging)",
                table.len() as u64,
                MemoryKind::Upload,
            )?;
            s.mapped_mut()?.copy_from_slice(&table);
            s
        };
        let mut rec = self.recorder()?;
        rec.copy(&staging, &out.sbt, 0, 0, table.len() as u64);
        rec.memory_barrier(
            (
                vk::PipelineStageFlags::TRANSFER,
                vk::AccessFlags::TRANSFER_WRITE,
            ),
            (RT_SHADER, vk::AccessFlags::SHADER_READ),
        );
        rec.submit_and_wait()?;
        let addr = out.sbt.device_address() + start;
        for g in 0..3u64 {
            out.regions[g as usize] = vk::StridedDeviceAddressRegionKHR {
                device_address: addr + g * region_size,
                // The ray-generation region's stride must equal its size.
                stride: if g == 0 { region_size } else { stride },
                size: region_size,
            };
        }
        Ok(out)
    }

    /// Traces `count` rays of `rays` (RAYS records) into `hits` (HITS records); returns the GPU
    /// time of the launch.
    pub fn trace_rt(
        &self,
        p: &RtPipeline,
        scene: &RtScene,
        rays: &Buffer,
        hits: &Buffer,
        count: u32,
    ) -> Result<f64> {
        let rt = self.rt()?;
        if rays.size < count as u64 * 32 || hits.size < count as u64 * 16 {
            bail!("khr-rt: buffers too small for {count} rays");
        }
        if count == 0 {
            return Ok(0.0);
        }
        let limit = self.max_binding_bytes();
        if rays.size > limit {
            bail!(
                "khr-rt: {} bytes of rays exceed the device's {limit}-byte binding limit",
                rays.size
            );
        }
        // One launch index per ray over the near-square image gridray's plain launch lays over a
        // ray list (ray::list_image), so the driver may group neighbouring rays of a list of
        // camera rays as that launch does: on an H200 the driver traced bench's primary rays
        // 4-19% faster so than in one row (docs/results.md §27).
        let max_w = (self.info.max_workgroup_count[0] as u64
            * self.info.max_workgroup_size[0] as u64)
            .min(rt.max_dispatch as u64)
            .max(1) as u32;
        let width = crate::ray::list_image(count as u64).0.min(max_w);
        let height = count.div_ceil(width);
        if width as u64 * height as u64 > rt.max_dispatch as u64 {
            bail!(
                "khr-rt: {count} rays exceed the device's {} ray-dispatch invocations",
                rt.max_dispatch
            );
        }
        let timer = self.timer(2)?;
        let mut rec = self.recorder()?;
        rec.reset_timer(&timer);
        rec.memory_barrier(
            (
                vk::PipelineStageFlags::TRANSFER
                    | vk::PipelineStageFlags::COMPUTE_SHADER
                    | RT_SHADER,
                vk::AccessFlags::TRANSFER_WRITE | vk::AccessFlags::SHADER_WRITE,
            ),
            (
                RT_SHADER,
                vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE,
            ),
        );
        let tlas = [scene.tlas.raw];
        let mut as_write = vk::WriteDescriptorSetAccelerationStructureKHR::default()
            .acceleration_structures(&tlas);
        let infos = [rays, hits].map(|b| {
            [vk::DescriptorBufferInfo::default()
                .buffer(b.raw)
                .offset(0)
                .range(vk::WHOLE_SIZE)]
        });
        let writes = [
            vk::WriteDescriptorSet::default()
                .dst_binding(0)
                .descriptor_type(vk::DescriptorType::ACCELERATION_STRUCTURE_KHR)
                .descriptor_count(1)
                .push_next(&mut as_write),
            vk::WriteDescriptorSet::default()
                .dst_binding(1)
                .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .buffer_info(&infos[0]),
            vk::WriteDescriptorSet::default()
                .dst_binding(2)
                .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .buffer_info(&infos[1]),
        ];
        let push: Vec<u8> = [count, width]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        rec.timestamp(&timer, 0);
        // SAFETY: the pipeline, its push-descriptor layout and the shader binding table regions are live and match; recording state.
        unsafe {
            let dev = &self.shared.device;
            dev.cmd_bind_pipeline(
                rec.cb,
                vk::PipelineBindPoint::RAY_TRACING_KHR,
                p.objects.pipeline,
            );
            self.shared.push_descriptor.cmd_push_descriptor_set(
                rec.cb,
                vk::PipelineBindPoint::RAY_TRACING_KHR,
                p.objects.layout,
                0,
                &writes,
            );
            dev.cmd_push_constants(
                rec.cb,
                p.objects.layout,
                vk::ShaderStageFlags::RAYGEN_KHR,
                0,
                &push,
            );
            rt.pipe.cmd_trace_rays(
                rec.cb,
                &p.regions[0],
                &p.regions[1],
                &p.regions[2],
                &vk::StridedDeviceAddressRegionKHR::default(),
                width,
                height,
                1,
            );
        }
        rec.timestamp(&timer, 1);
        rec.memory_barrier(
            (RT_SHADER, vk::AccessFlags::SHADER_WRITE),
            (
                vk::PipelineStageFlags::TRANSFER | vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::AccessFlags::TRANSFER_READ | vk::AccessFlags::SHADER_READ,
            ),
        );
        rec.submit_and_wait()
            .context("tracing with the driver's ray-tracing pipeline")?;
        Ok(timer.elapsed_ms(&[(0, 1)])?[0])
    }
}
