//! `gridray devices`.

use super::args::DeviceArgs;
use super::output::json;
use crate::measure::report::Header;
use crate::vk::{list_devices, DeviceInfo};
use anyhow::Result;

pub fn run(a: &DeviceArgs) -> Result<()> {
    let devices = list_devices()?;
    if json(&a.json, || Header::new(None, Vec::new()), &devices)? {
        return Ok(());
    }
    if devices.is_empty() {
        println!("no Vulkan devices");
    }
    devices.iter().for_each(print);
    Ok(())
}

fn print(d: &DeviceInfo) {
    println!("[{}] {} ({})", d.index, d.name, d.kind);
    println!(
        "    Vulkan {}, driver {} {} ({})",
        d.api_version, d.driver_name, d.driver_version, d.driver_info
    );
    let control = if d.subgroup_size_control {
        "selectable"
    } else {
        "fixed"
    };
    println!(
        "    subgroup size {} (range {}..{}, {control})",
        d.subgroup_size, d.min_subgroup_size, d.max_subgroup_size
    );
    println!(
        "    storage binding {} MiB, workgroups {:?}, workgroup size {:?} / {} invocations, shared {} KiB",
        d.max_storage_buffer_range >> 20,
        d.max_workgroup_count,
        d.max_workgroup_size,
        d.max_workgroup_invocations,
        d.max_shared_memory >> 10
    );
    println!(
        "    timestamps: {} ns per tick, {} valid bits",
        d.timestamp_period_ns, d.timestamp_valid_bits
    );
    println!(
        "    pipeline statistics (--kernel-stats): {}",
        if d.pipeline_statistics {
            "reported"
        } else {
            "not reported"
        }
    );
    match d.unsupported_reason() {
        None => println!("    usable by gridray"),
        Some(r) => println!("    not usable: {r}"),
    }
}
