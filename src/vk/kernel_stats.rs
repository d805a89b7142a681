//! The driver's statistics of a compute pipeline (VK_KHR_pipeline_executable_properties): what
//! the compiler made of a kernel, such as its registers per invocation and the subgroups an SM
//! holds, which set how much memory latency a kernel can hide. `--kernel-stats` prints them.

use ash::vk;

/// One line: every executable of `pipeline` with its statistics as the driver names them, or why
/// there are none. `pipeline` must have been created with CAPTURE_STATISTICS on this device.
pub(crate) fn describe(
    fns: &ash::khr::pipeline_executable_properties::Device,
    pipeline: vk::Pipeline,
) -> String {
    let info = vk::PipelineInfoKHR::default().pipeline(pipeline);
    // SAFETY: the pipeline is alive and belongs to the device `fns` was loaded for.
    let executables = match unsafe { fns.get_pipeline_executable_properties(&info) } {
        Ok(e) => e,
        Err(e) => return format!("no statistics ({e})"),
    };
    let mut parts = Vec::new();
    for (i, exe) in executables.iter().enumerate() {
        let exe_info = vk::PipelineExecutableInfoKHR::default()
            .pipeline(pipeline)
            .executable_index(i as u32);
        // SAFETY: as above; the index is one the driver listed.
        let stats = match unsafe { fns.get_pipeline_executable_statistics(&exe_info) } {
            Ok(s) => s,
            Err(e) => {
                parts.push(format!("executable {i}: no statistics ({e})"));
                continue;
            }
        };
        let values: Vec<String> = stats.iter().map(statistic).collect();
        let name = exe
            .name_as_c_str()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let head = if executables.len() > 1 || !name.is_empty() {
            format!("{name}: ")
        } else {
            String::new()
        };
        parts.push(format!(
            "{head}subgroup {}, {}",
            exe.subgroup_size,
            values.join(", ")
        ));
    }
    if parts.is_empty() {
        return "no executables reported".into();
    }
    parts.join("; ")
}

fn statistic(s: &vk::PipelineExecutableStatisticKHR) -> String {
    let name = s
        .name_as_c_str()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // SAFETY: `format` says which member of the union the driver wrote.
    let value = unsafe {
        match s.format {
            vk::PipelineExecutableStatisticFormatKHR::BOOL32 => {
                (s.value.b32 == vk::TRUE).to_string()
            }
            vk::PipelineExecutableStatisticFormatKHR::INT64 => s.value.i64.to_string(),
            vk::PipelineExecutableStatisticFormatKHR::UINT64 => s.value.u64.to_string(),
            vk::PipelineExecutableStatisticFormatKHR::FLOAT64 => format!("{:.3}", s.value.f64),
            _ => "?".into(),
        }
    };
    format!("{name} {value}")
}
