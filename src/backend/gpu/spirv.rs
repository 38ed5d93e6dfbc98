//! The SPIR-V wgpu would hand a Vulkan device: naga's, with the options wgpu-hal 30 derives
//! from the device's features (`vulkan/adapter.rs`, `naga_options`) and per pipeline
//! (`vulkan/device.rs`, `compile_stage`), derived here the same way from what the raw device
//! reports (`DeviceFacts`, filled by `compiler::Compiler::open`).

use crate::error::GpuError;
use crate::{Error, Result};
use ash::vk;
use naga::back::spv;

/// What of a physical device wgpu-hal reads to choose naga's options and the device's
/// robustness features.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DeviceFacts {
    pub name: String,
    /// The driver's name and info (`VkPhysicalDeviceDriverProperties`), e.g. "radv" and
    /// "Mesa 25.0.7".
    pub driver: String,
    pub driver_info: String,
    pub api_version: u32,
    pub vendor_id: u32,
    pub cpu: bool,
    /// Whether the driver implements `VK_KHR_pipeline_executable_properties` (llvmpipe does
    /// not: its pipelines are compiled, with no statistics).
    pub statistics: bool,
    pub robust_buffer_access: bool,
    /// `VK_EXT_robustness2`: present, and its `robustBufferAccess2` and `robustImageAccess2`.
    pub robustness2: Option<(bool, bool)>,
    /// `VK_EXT_image_robustness` (core in 1.3): present, and its `robustImageAccess`.
    pub image_robustness: Option<bool>,
    /// `shaderZeroInitializeWorkgroupMemory` (core in 1.3, else its extension).
    pub zero_initialize_workgroup_memory: Option<bool>,
    pub integer_dot_product: bool,
    pub int8: bool,
    pub image_cube_array: bool,
    pub sample_rate_shading: bool,
    /// `VK_EXT_mesh_shader`'s least mesh workgroup count a dimension and total (0 without it):
    /// wgpu's limits, which reach naga's options (task shaders alone use them).
    pub mesh_workgroups: (u32, u32),
}

impl DeviceFacts {
    /// Whether wgpu's instance would ask naga for debug info (`InstanceFlags::DEBUG`: debug
    /// builds, or `WGPU_DEBUG=1`), as the project's instance does (`device::adapter`).
    pub fn instance_debug() -> bool {
        wgpu::InstanceDescriptor::new_without_display_handle().flags.contains(wgpu::InstanceFlags::DEBUG)
    }

    /// wgpu-hal's `robust_image_access`: robustness2's image flag where that extension is, else
    /// image robustness'.
    pub fn robust_image_access(&self) -> bool {
        match self.robustness2 {
            Some((_, image2)) => image2,
            None => self.image_robustness.unwrap_or(false),
        }
    }
}

/// naga's SPIR-V options as wgpu-hal 30 derives them for a device opened with no optional
/// wgpu features beyond timestamp queries (`GpuDevice::new`): the capabilities always
/// available, the downlevel and private capabilities the device has, the SPIR-V version of
/// its Vulkan version, bounds checks left to the driver where it has `robustBufferAccess2`,
/// and workgroup memory zeroed natively where the device can. Line for line with
/// `wgpu-hal/src/vulkan/adapter.rs` (`naga_options`); a new naga field fails to compile here.
pub fn naga_options(f: &DeviceFacts, debug: bool) -> spv::Options<'static> {
    use naga::proc::{BoundsCheckPolicies, BoundsCheckPolicy};
    use spv::Capability as C;
    let mut capabilities = vec![
        C::Shader,
        C::Matrix,
        C::Sampled1D,
        C::Image1D,
        C::ImageQuery,
        C::DerivativeControl,
        C::StorageImageExtendedFormats,
    ];
    if f.image_cube_array {
        capabilities.push(C::SampledCubeArray);
    }
    if f.sample_rate_shading {
        capabilities.push(C::SampleRateShading);
    }
    if f.integer_dot_product {
        capabilities.extend([
            C::DotProductInputAllKHR,
            C::DotProductInput4x8BitKHR,
            C::DotProductInput4x8BitPackedKHR,
            C::DotProductKHR,
        ]);
    }
    if f.int8 {
        capabilities.push(C::Int8);
    }
    let mut flags = spv::WriterFlags::empty();
    flags.set(spv::WriterFlags::DEBUG, debug);
    flags.set(spv::WriterFlags::LABEL_VARYINGS, f.vendor_id != 0x5143);
    flags.set(spv::WriterFlags::FORCE_POINT_SIZE, true);
    // wgpu also asks for `shader_non_semantic_info` (or Vulkan 1.3); the flags reach ray queries
    // alone, which no kernel has.
    flags.set(
        spv::WriterFlags::PRINT_ON_RAY_QUERY_INITIALIZATION_FAIL | spv::WriterFlags::PRINT_ON_TRACE_RAYS_FAIL,
        debug && f.api_version >= vk::API_VERSION_1_3,
    );
    let (buffer2, unchecked_images) = (f.robustness2.is_some_and(|r| r.0), f.robust_image_access());
    let checked = |unchecked: bool| if unchecked { BoundsCheckPolicy::Unchecked } else { BoundsCheckPolicy::Restrict };
    spv::Options {
        lang_version: match f.api_version {
            v if v < vk::API_VERSION_1_1 => (1, 0),
            v if v < vk::API_VERSION_1_2 => (1, 3),
            v if v < vk::API_VERSION_1_3 => (1, 5),
            _ => (1, 6),
        },
        flags,
        capabilities: Some(capabilities.into_iter().collect()),
        bounds_check_policies: BoundsCheckPolicies {
            index: BoundsCheckPolicy::Restrict,
            buffer: checked(buffer2),
            image_load: checked(unchecked_images),
            binding_array: BoundsCheckPolicy::Unchecked,
        },
        zero_initialize_workgroup_memory: if f.zero_initialize_workgroup_memory == Some(true) {
            spv::ZeroInitializeWorkgroupMemoryMode::Native
        } else {
            spv::ZeroInitializeWorkgroupMemoryMode::Polyfill
        },
        force_loop_bounding: true,
        ray_query_initialization_tracking: true,
        use_storage_input_output_16: false,
        fake_missing_bindings: false,
        binding_map: Default::default(),
        debug_info: None,
        task_dispatch_limits: Some(naga::back::TaskDispatchLimits {
            max_mesh_workgroups_per_dim: f.mesh_workgroups.0,
            max_mesh_workgroups_total: f.mesh_workgroups.1,
        }),
        mesh_shader_primitive_indices_clamp: true,
        trace_ray_argument_validation: true,
        emit_int_div_checks: true,
    }
}

/// A WGSL module parsed and validated as wgpu-core does (`create_shader_module`).
pub struct Module {
    module: naga::Module,
    info: naga::valid::ModuleInfo,
    source: String,
}

impl Module {
    pub fn parse(what: &str, wgsl: &str) -> Result<Module> {
        let invalid = |message: String| {
            Error::from(GpuError::Failed { adapter: "naga".into(), what: "compiling a shader", message })
        };
        let module =
            naga::front::wgsl::parse_str(wgsl).map_err(|e| invalid(format!("{what}: {}", e.emit_to_string(wgsl))))?;
        let info =
            naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
                .validate(&module)
                .map_err(|e| invalid(format!("{what}: {}", e.emit_to_string(wgsl))))?;
        Ok(Module { module, info, source: wgsl.to_string() })
    }

    /// The operations `entry` executes, weighted (`executed`).
    pub fn executed(&self, entry: &str, weights: &super::executed::Weights) -> Result<super::executed::Tally> {
        super::executed::Counter::new(&self.module, &self.source, weights).entry(entry)
    }

    /// The compute entry points, in the module's order.
    pub fn entry_points(&self) -> Vec<String> {
        self.module
            .entry_points
            .iter()
            .filter(|e| e.stage == naga::ShaderStage::Compute)
            .map(|e| e.name.clone())
            .collect()
    }

    /// Whether each bound buffer is a uniform (else storage), by binding number in group 0:
    /// the layout wgpu derives from the shader.
    pub fn bindings(&self) -> Vec<(u32, bool)> {
        let mut b: Vec<(u32, bool)> = (self.module.global_variables.iter())
            .filter_map(|(_, v)| v.binding.as_ref().map(|r| (r.binding, v.space == naga::AddressSpace::Uniform)))
            .collect();
        b.sort();
        b
    }

    /// The SPIR-V of one entry point, as wgpu-hal's `compile_stage` writes it (wgpu-hal opens
    /// every Vulkan device with `SEPARATE_ENTRY_POINTS`): the module reduced to the entry
    /// point, the variant's runtime checks applied to the device's options, workgroup memory
    /// zeroed (`PipelineCompilationOptions`' default).
    pub fn spirv(
        &self,
        options: &spv::Options<'_>,
        entry: &str,
        checks: wgpu::ShaderRuntimeChecks,
    ) -> Result<Vec<u32>> {
        let failed =
            |message: String| Error::from(GpuError::Failed { adapter: "naga".into(), what: "writing SPIR-V", message });
        let mut o = options.clone();
        if !checks.bounds_checks {
            let u = naga::proc::BoundsCheckPolicy::Unchecked;
            o.bounds_check_policies =
                naga::proc::BoundsCheckPolicies { index: u, buffer: u, image_load: u, binding_array: u };
        }
        o.force_loop_bounding &= checks.force_loop_bounding;
        o.ray_query_initialization_tracking &= checks.ray_query_initialization_tracking;
        if !checks.task_shader_dispatch_tracking {
            o.task_dispatch_limits = None;
        }
        o.mesh_shader_primitive_indices_clamp = checks.mesh_shader_primitive_indices_clamp;
        o.emit_int_div_checks = checks.int_div_checks;
        // wgpu-hal numbers a set's Vulkan bindings by their place in the bind group layout,
        // which lists the shader's bindings in order (`GpuBackend`'s layout, 0 to 6).
        o.binding_map = (self.bindings().iter().enumerate())
            .map(|(k, &(binding, _))| {
                let at = spv::BindingInfo { descriptor_set: 0, binding: k as u32, binding_array_size: None };
                (naga::ResourceBinding { group: 0, binding }, at)
            })
            .collect();
        let stage = naga::ShaderStage::Compute;
        let (module, info) = naga::back::pipeline_constants::process_overrides(
            &self.module,
            &self.info,
            Some((stage, entry)),
            &Default::default(),
        )
        .map_err(|e| failed(format!("{entry}: {e}")))?;
        let pipeline = spv::PipelineOptions { entry_point: entry.to_string(), shader_stage: stage };
        spv::write_vec(&module, &info, &o, Some(&pipeline)).map_err(|e| failed(format!("{entry}: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use naga::proc::BoundsCheckPolicy::{Restrict, Unchecked};

    #[test]
    fn the_options_follow_the_device_as_wgpu_hal_derives_them() {
        // llvmpipe's: Vulkan 1.3, robustness2 with both flags, workgroup memory zeroed natively.
        let lvp = DeviceFacts {
            api_version: vk::API_VERSION_1_3,
            robustness2: Some((true, true)),
            zero_initialize_workgroup_memory: Some(true),
            ..Default::default()
        };
        let o = naga_options(&lvp, false);
        assert_eq!(o.lang_version, (1, 6));
        assert_eq!((o.bounds_check_policies.index, o.bounds_check_policies.buffer), (Restrict, Unchecked));
        assert_eq!(o.bounds_check_policies.image_load, Unchecked);
        assert!(matches!(o.zero_initialize_workgroup_memory, spv::ZeroInitializeWorkgroupMemoryMode::Native));
        assert_eq!(o.capabilities.as_ref().map(|c| c.len()), Some(7));
        // A Vulkan 1.2 device without robustness2 or the zeroing feature.
        let old =
            DeviceFacts { api_version: vk::API_VERSION_1_2, int8: true, image_cube_array: true, ..Default::default() };
        let o = naga_options(&old, true);
        assert_eq!(o.lang_version, (1, 5));
        assert_eq!((o.bounds_check_policies.buffer, o.bounds_check_policies.image_load), (Restrict, Restrict));
        assert!(matches!(o.zero_initialize_workgroup_memory, spv::ZeroInitializeWorkgroupMemoryMode::Polyfill));
        let caps = o.capabilities.expect("a capability set");
        assert!(caps.contains(&spv::Capability::Int8) && caps.contains(&spv::Capability::SampledCubeArray));
        assert!(
            o.flags.contains(spv::WriterFlags::DEBUG) && !o.flags.contains(spv::WriterFlags::PRINT_ON_TRACE_RAYS_FAIL)
        );
        // robustness2 without its buffer flag keeps naga's checks; its image flag decides images.
        let r = DeviceFacts { robustness2: Some((false, true)), image_robustness: Some(false), ..Default::default() };
        let o = naga_options(&r, false);
        assert_eq!((o.bounds_check_policies.buffer, o.bounds_check_policies.image_load), (Restrict, Unchecked));
        assert_eq!(o.lang_version, (1, 0));
    }

    #[test]
    fn a_variant_without_loop_bounding_writes_other_spirv_and_bindings_follow_the_shader() {
        use crate::backend::gpu::{shader_source, GpuKernel, GpuVariant};
        let g = crate::experiment::config::Config::paper().grids;
        let m =
            Module::parse("invocation", &shader_source(&g, GpuKernel::Invocation, GpuVariant::default(), 8)).unwrap();
        assert_eq!(m.entry_points(), ["begin_block", "init_weights", "run_steps"]);
        // GpuBackend's layout: 0-3 and 6 storage, 4-5 uniform.
        let uniform: Vec<bool> = m.bindings().iter().map(|b| b.1).collect();
        assert_eq!(uniform, [false, false, false, false, true, true, false]);
        let o = naga_options(&DeviceFacts { api_version: vk::API_VERSION_1_3, ..Default::default() }, false);
        let bounded = m.spirv(&o, "run_steps", wgpu::ShaderRuntimeChecks::checked()).unwrap();
        let free = wgpu::ShaderRuntimeChecks { force_loop_bounding: false, ..wgpu::ShaderRuntimeChecks::checked() };
        let unbounded = m.spirv(&o, "run_steps", free).unwrap();
        assert_eq!(bounded[0], 0x0723_0203, "the SPIR-V magic number");
        assert!(unbounded.len() < bounded.len(), "{} words against {}", unbounded.len(), bounded.len());
    }
}
