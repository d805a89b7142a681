//! One compute pipeline per shader, with its workgroup shape and options as specialization
//! constants and its storage buffers bound through push descriptors.

use super::context::{Context, Shared};
use anyhow::{bail, Context as _, Result};
use ash::vk;
use std::sync::Arc;

/// What a kernel is built from. Specialization constant ids 0 and 1 are the workgroup's x and y size
/// (`local_size_x_id = 0, local_size_y_id = 1` in every shader); `spec` adds the shader's own from id 2.
#[derive(Clone, Debug)]
pub struct KernelDesc {
    pub name: &'static str,
    pub spirv: &'static [u8],
    pub bindings: u32,
    pub push_bytes: u32,
    pub local: [u32; 2],
    pub spec: Vec<(u32, u32)>,
    /// Force this subgroup size (needs subgroup size control).
    pub subgroup_size: Option<u32>,
    /// The shader's scans rely on full subgroups.
    pub full_subgroups: bool,
    /// Which variant of the shader this is, for `--kernel-stats` (empty: the name says it all).
    pub label: String,
    /// Bindings (bit i: binding i) that are uniform buffers rather than storage buffers.
    pub uniform: u32,
}

impl KernelDesc {
    pub fn new(name: &'static str, spirv: &'static [u8], bindings: u32, push_bytes: u32) -> Self {
        KernelDesc {
            name,
            spirv,
            bindings,
            push_bytes,
            local: [256, 1],
            spec: Vec::new(),
            subgroup_size: None,
            full_subgroups: false,
            label: String::new(),
            uniform: 0,
        }
    }
    /// Binding `b` is a uniform buffer: small read-only parameters that the driver can keep in
    /// its constant cache instead of the kernel's registers.
    pub fn uniform(mut self, b: u32) -> Self {
        self.uniform |= 1 << b;
        self
    }
    pub fn label(mut self, label: String) -> Self {
        self.label = label;
        self
    }
    pub fn local(mut self, x: u32, y: u32) -> Self {
        self.local = [x, y];
        self
    }
    pub fn spec(mut self, id: u32, value: u32) -> Self {
        self.spec.push((id, value));
        self
    }
    pub fn full_subgroups(mut self) -> Self {
        self.full_subgroups = true;
        self
    }
}

pub struct Kernel {
    pub(super) objects: PipelineObjects,
    pub bindings: u32,
    /// Bindings that are uniform buffers (KernelDesc::uniform).
    pub uniform: u32,
    pub push_bytes: u32,
    pub local: [u32; 2],
    pub name: &'static str,
    /// Whether the pipeline requires full subgroups (asked for, and the device can guarantee it
    /// for this workgroup).
    pub full_subgroups: bool,
}

/// The descriptor type of binding `b` of a kernel whose uniform-buffer bindings are `uniform`.
pub(super) fn binding_type(uniform: u32, b: u32) -> vk::DescriptorType {
    if uniform & (1 << b) != 0 {
        vk::DescriptorType::UNIFORM_BUFFER
    } else {
        vk::DescriptorType::STORAGE_BUFFER
    }
}

/// Shader modules that are destroyed when this goes out of scope: a pipeline keeps what it needs.
pub(super) struct Modules<'a> {
    dev: &'a ash::Device,
    pub(super) list: Vec<vk::ShaderModule>,
}

impl Drop for Modules<'_> {
    fn drop(&mut self) {
        for m in &self.list {
            // SAFETY: the modules were made on this device; a pipeline created from them keeps what it needs.
            unsafe { self.dev.destroy_shader_module(*m, None) };
        }
    }
}

impl<'a> Modules<'a> {
    pub(super) fn new(dev: &'a ash::Device) -> Self {
        Modules {
            dev,
            list: Vec::new(),
        }
    }

    /// Adds a module made from embedded SPIR-V bytes.
    pub(super) fn add(&mut self, spirv: &[u8], name: &str) -> Result<vk::ShaderModule> {
        let words = ash::util::read_spv(&mut std::io::Cursor::new(spirv))
            .with_context(|| format!("reading the embedded SPIR-V of {name}"))?;
        // SAFETY: `words` is SPIR-V read and aligned by `read_spv`; the device is live.
        let m = unsafe {
            self.dev
                .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)
        }
        .with_context(|| format!("creating shader module {name}"))?;
        self.list.push(m);
        Ok(m)
    }
}

/// A pipeline with its layouts, destroyed together. Owned from the moment the layouts exist, with a
/// null pipeline until it is created, so that every error path frees what was made (destroying a
/// null handle is a no-op).
pub(super) struct PipelineObjects {
    shared: Arc<Shared>,
    pub(super) pipeline: vk::Pipeline,
    pub(super) layout: vk::PipelineLayout,
    set_layout: vk::DescriptorSetLayout,
}

impl Drop for PipelineObjects {
    fn drop(&mut self) {
        // SAFETY: no command buffer using these objects is pending (submissions are waited for); null handles are no-ops.
        unsafe {
            let d = &self.shared.device;
            d.destroy_pipeline(self.pipeline, None);
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}

/// A push-descriptor set layout with one descriptor of each of `types` at bindings 0, 1, ..., and
/// a pipeline layout over it with `push_bytes` of push constants, both visible to `stages`; the
/// pipeline itself is still to be created.
pub(super) fn push_layouts(
    shared: &Arc<Shared>,
    types: &[vk::DescriptorType],
    stages: vk::ShaderStageFlags,
    push_bytes: u32,
) -> Result<PipelineObjects> {
    let dev = &shared.device;
    let bindings: Vec<_> = types
        .iter()
        .enumerate()
        .map(|(b, ty)| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(b as u32)
                .descriptor_type(*ty)
                .descriptor_count(1)
                .stage_flags(stages)
        })
        .collect();
    // SAFETY: the bindings slice outlives the call; push-descriptor set layouts are supported (checked at device choice).
    let set_layout = unsafe {
        dev.create_descriptor_set_layout(
            &vk::DescriptorSetLayoutCreateInfo::default()
                .flags(vk::DescriptorSetLayoutCreateFlags::PUSH_DESCRIPTOR_KHR)
                .bindings(&bindings),
            None,
        )
    }
    .context("creating a descriptor set layout")?;
    let ranges = [vk::PushConstantRange::default()
        .stage_flags(stages)
        .offset(0)
        .size(push_bytes.max(4))];
    let set_layouts = [set_layout];
    // SAFETY: the set layout was just created and the push-constant range is within the device's limit.
    let layout = unsafe {
        dev.create_pipeline_layout(
            &vk::PipelineLayoutCreateInfo::default()
                .set_layouts(&set_layouts)
                .push_constant_ranges(&ranges),
            None,
        )
    };
    match layout {
        Ok(layout) => Ok(PipelineObjects {
            shared: shared.clone(),
            pipeline: vk::Pipeline::null(),
            layout,
            set_layout,
        }),
        Err(e) => {
            // SAFETY: the layout is unused: the pipeline layout that would have used it failed to be created.
            unsafe { dev.destroy_descriptor_set_layout(set_layout, None) };
            bail!("creating a pipeline layout: {e}")
        }
    }
}

impl Context {
    pub fn kernel(&self, desc: &KernelDesc) -> Result<Kernel> {
        let info = &self.info;
        let [x, y] = desc.local;
        if x == 0
            || y == 0
            || x * y > info.max_workgroup_invocations
            || x > info.max_workgroup_size[0]
            || y > info.max_workgroup_size[1]
        {
            bail!(
                "{}: workgroup {x}x{y} is outside this device's limits ({} invocations, {}x{} maximum)",
                desc.name, info.max_workgroup_invocations, info.max_workgroup_size[0], info.max_workgroup_size[1]
            );
        }
        if x * y > 1024 {
            bail!("{}: workgroup {x}x{y} exceeds the 1024 invocations gridray's shaders are sized for", desc.name);
        }
        if desc.push_bytes > info.max_push_constants {
            bail!(
                "{}: {} bytes of push constants exceed the device's {}",
                desc.name,
                desc.push_bytes,
                info.max_push_constants
            );
        }
        if let Some(s) = desc.subgroup_size {
            if !info.subgroup_size_control
                || s < info.min_subgroup_size
                || s > info.max_subgroup_size
                || !s.is_power_of_two()
            {
                bail!(
                    "{}: subgroup size {s} cannot be required on this device (supported {}..{}{})",
                    desc.name,
                    info.min_subgroup_size,
                    info.max_subgroup_size,
                    if info.subgroup_size_control {
                        ""
                    } else {
                        ", no subgroup size control"
                    }
                );
            }
        }
        let dev = &self.shared.device;
        let mut modules = Modules::new(dev);
        let module = modules.add(desc.spirv, desc.name)?;
        let types: Vec<_> = (0..desc.bindings)
            .map(|b| binding_type(desc.uniform, b))
            .collect();
        let mut objects = push_layouts(
            &self.shared,
            &types,
            vk::ShaderStageFlags::COMPUTE,
            desc.push_bytes,
        )?;
        let layout = objects.layout;

        let mut values: Vec<(u32, u32)> = vec![(0, x), (1, y)];
        values.extend(desc.spec.iter().copied());
        let entries: Vec<_> = values
            .iter()
            .enumerate()
            .map(|(i, (id, _))| vk::SpecializationMapEntry {
                constant_id: *id,
                offset: (i * 4) as u32,
                size: 4,
            })
            .collect();
        let data: Vec<u8> = values.iter().flat_map(|(_, v)| v.to_le_bytes()).collect();
        let spec = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(&data);
        let mut flags = vk::PipelineShaderStageCreateFlags::empty();
        let full_ok = desc.full_subgroups
            && info.subgroup_size_control
            && x % desc.subgroup_size.unwrap_or(info.max_subgroup_size) == 0;
        if full_ok {
            flags |= vk::PipelineShaderStageCreateFlags::REQUIRE_FULL_SUBGROUPS;
        }
        let mut required = vk::PipelineShaderStageRequiredSubgroupSizeCreateInfo::default()
            .required_subgroup_size(desc.subgroup_size.unwrap_or(0));
        let mut stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main")
            .specialization_info(&spec)
            .flags(flags);
        if desc.subgroup_size.is_some() {
            stage = stage.push_next(&mut required);
        }
        let stats = self.shared.exec_props.as_ref();
        let create_flags = match stats {
            Some(_) => vk::PipelineCreateFlags::CAPTURE_STATISTICS_KHR,
            None => vk::PipelineCreateFlags::empty(),
        };
        // SAFETY: modules, layout and specialization data outlive the call; the layout matches the shader's bindings.
        let created = unsafe {
            dev.create_compute_pipelines(
                vk::PipelineCache::null(),
                &[vk::ComputePipelineCreateInfo::default()
                    .flags(create_flags)
                    .stage(stage)
                    .layout(layout)],
                None,
            )
        };
        objects.pipeline = match created {
            Ok(p) => p[0],
            Err((_, e)) => bail!("creating compute pipeline {}: {e}", desc.name),
        };
        if let Some(fns) = stats {
            let what = match desc.label.as_str() {
                "" => format!("{} ({x}x{y})", desc.name),
                l => format!("{} [{l}] ({x}x{y})", desc.name),
            };
            eprintln!(
                "kernel {what}: {}",
                super::kernel_stats::describe(fns, objects.pipeline)
            );
        }
        Ok(Kernel {
            objects,
            bindings: desc.bindings,
            uniform: desc.uniform,
            push_bytes: desc.push_bytes,
            local: desc.local,
            name: desc.name,
            full_subgroups: full_ok,
        })
    }
}
