//! A GPU compiler's own statistics of a kernel: raw Vulkan (ash) with
//! `VK_KHR_pipeline_executable_properties`, which wgpu does not expose, on any Vulkan device
//! (RADV's null device too, which wgpu 30 cannot open), of the SPIR-V `spirv` writes as wgpu
//! would for that device.

use super::spirv::DeviceFacts;
use crate::error::GpuError;
use crate::{Error, Result};
use ash::vk;
use std::ffi::CStr;

/// One statistic as the driver names, describes and types it.
#[derive(Clone, Debug, PartialEq)]
pub struct Statistic {
    pub name: String,
    pub description: String,
    pub value: Value,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Bool(bool),
    I64(i64),
    U64(u64),
    F64(f64),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Bool(b) => write!(f, "{b}"),
            Value::I64(v) => write!(f, "{v}"),
            Value::U64(v) => write!(f, "{v}"),
            Value::F64(v) => write!(f, "{v}"),
        }
    }
}

/// One executable of a pipeline (a compute pipeline has one on RADV) and its statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct Executable {
    pub name: String,
    pub statistics: Vec<Statistic>,
}

fn text(chars: &[std::ffi::c_char]) -> String {
    // SAFETY: Vulkan's fixed-size strings end in a NUL within the array.
    unsafe { CStr::from_ptr(chars.as_ptr()) }.to_string_lossy().into_owned()
}

/// A Vulkan device opened for pipeline statistics, with the robustness and workgroup-memory
/// features wgpu enables on it (they change the code the driver makes).
pub struct Compiler {
    _entry: ash::Entry,
    instance: ash::Instance,
    device: ash::Device,
    executables: Option<ash::khr::pipeline_executable_properties::Device>,
    pub facts: DeviceFacts,
}

impl Compiler {
    /// Opens the device wgpu would prefer (a discrete GPU, then an integrated, a virtual, any
    /// other, a CPU).
    pub fn open() -> Result<Compiler> {
        let no = |reason: String| Error::from(GpuError::NoAdapter { reason });
        // SAFETY: loads the system's Vulkan loader, as wgpu-hal does.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| no(format!("no Vulkan loader (libvulkan.so.1): {e}")))?;
        let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
        // SAFETY: a plain instance, no layers or extensions; destroyed in Drop.
        let instance =
            unsafe { entry.create_instance(&vk::InstanceCreateInfo::default().application_info(&app), None) }
                .map_err(|e| no(format!("vkCreateInstance: {e}")))?;
        match Self::open_device(entry.clone(), &instance) {
            Ok((device, facts)) => {
                let executables =
                    facts.statistics.then(|| ash::khr::pipeline_executable_properties::Device::new(&instance, &device));
                Ok(Compiler { _entry: entry, instance, device, executables, facts })
            }
            Err(e) => {
                // SAFETY: nothing was made from the instance but the failed device.
                unsafe { instance.destroy_instance(None) };
                Err(e)
            }
        }
    }

    fn open_device(_entry: ash::Entry, instance: &ash::Instance) -> Result<(ash::Device, DeviceFacts)> {
        // SAFETY: queries of a live instance.
        let devices = unsafe { instance.enumerate_physical_devices() }
            .map_err(|e| Error::from(GpuError::NoAdapter { reason: format!("vkEnumeratePhysicalDevices: {e}") }))?;
        let rank = |t: vk::PhysicalDeviceType| match t {
            vk::PhysicalDeviceType::DISCRETE_GPU => 0,
            vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
            vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
            vk::PhysicalDeviceType::CPU => 4,
            _ => 3,
        };
        let pd = *(devices.iter())
            .min_by_key(|&&pd| rank(unsafe { instance.get_physical_device_properties(pd) }.device_type))
            .ok_or_else(|| Error::from(GpuError::NoAdapter { reason: "no Vulkan device".into() }))?;
        // SAFETY: queries of a physical device of the live instance.
        let (props, exts) = unsafe {
            (
                instance.get_physical_device_properties(pd),
                instance.enumerate_device_extension_properties(pd).unwrap_or_default(),
            )
        };
        let has = |name: &CStr| exts.iter().any(|e| e.extension_name_as_c_str() == Ok(name));
        let name = text(&props.device_name);
        let failed = |what: &'static str, message: String| {
            Error::from(GpuError::Failed { adapter: name.clone(), what, message })
        };
        let v13 = props.api_version >= vk::API_VERSION_1_3;
        let (robust2, image_robust) = (has(ash::ext::robustness2::NAME), v13 || has(ash::ext::image_robustness::NAME));
        let zero_init = v13 || has(ash::khr::zero_initialize_workgroup_memory::NAME);
        let dot = v13 || has(ash::khr::shader_integer_dot_product::NAME);
        let f16i8 = props.api_version >= vk::API_VERSION_1_2 || has(ash::khr::shader_float16_int8::NAME);
        let mut r2 = vk::PhysicalDeviceRobustness2FeaturesEXT::default();
        let mut ir = vk::PhysicalDeviceImageRobustnessFeaturesEXT::default();
        let mut zi = vk::PhysicalDeviceZeroInitializeWorkgroupMemoryFeatures::default();
        let mut dp = vk::PhysicalDeviceShaderIntegerDotProductFeatures::default();
        let mut i8 = vk::PhysicalDeviceShaderFloat16Int8Features::default();
        let mut features = vk::PhysicalDeviceFeatures2::default();
        if robust2 {
            features = features.push_next(&mut r2);
        }
        if image_robust {
            features = features.push_next(&mut ir);
        }
        if zero_init {
            features = features.push_next(&mut zi);
        }
        if dot {
            features = features.push_next(&mut dp);
        }
        if f16i8 {
            features = features.push_next(&mut i8);
        }
        // SAFETY: the chain's structs live across the call.
        unsafe { instance.get_physical_device_features2(pd, &mut features) };
        let core = features.features;
        let mut mesh = vk::PhysicalDeviceMeshShaderPropertiesEXT::default();
        let mut driver = vk::PhysicalDeviceDriverProperties::default();
        let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut driver);
        if has(ash::ext::mesh_shader::NAME) {
            props2 = props2.push_next(&mut mesh);
        }
        // SAFETY: as above.
        unsafe { instance.get_physical_device_properties2(pd, &mut props2) };
        let facts = DeviceFacts {
            name: name.clone(),
            driver: text(&driver.driver_name),
            driver_info: text(&driver.driver_info),
            api_version: props.api_version,
            vendor_id: props.vendor_id,
            cpu: props.device_type == vk::PhysicalDeviceType::CPU,
            statistics: has(ash::khr::pipeline_executable_properties::NAME),
            robust_buffer_access: core.robust_buffer_access != 0,
            robustness2: robust2.then_some((r2.robust_buffer_access2 != 0, r2.robust_image_access2 != 0)),
            image_robustness: image_robust.then_some(ir.robust_image_access != 0),
            zero_initialize_workgroup_memory: zero_init.then_some(zi.shader_zero_initialize_workgroup_memory != 0),
            integer_dot_product: dot && dp.shader_integer_dot_product != 0,
            int8: f16i8 && i8.shader_int8 != 0,
            image_cube_array: core.image_cube_array != 0,
            sample_rate_shading: core.sample_rate_shading != 0,
            mesh_workgroups: (
                mesh.max_mesh_work_group_count.into_iter().min().unwrap_or(0),
                mesh.max_mesh_work_group_total_count,
            ),
        };

        // The features wgpu-hal enables that change compute code (`PhysicalDeviceFeatures::from_extensions_and_requested_features`).
        let mut extensions = Vec::new();
        let mut on_exec =
            vk::PhysicalDevicePipelineExecutablePropertiesFeaturesKHR::default().pipeline_executable_info(true);
        let mut on_r2 = vk::PhysicalDeviceRobustness2FeaturesEXT::default()
            .robust_buffer_access2(r2.robust_buffer_access2 != 0)
            .robust_image_access2(r2.robust_image_access2 != 0);
        let mut on_ir =
            vk::PhysicalDeviceImageRobustnessFeaturesEXT::default().robust_image_access(facts.robust_image_access());
        let mut on_zi = vk::PhysicalDeviceZeroInitializeWorkgroupMemoryFeatures::default()
            .shader_zero_initialize_workgroup_memory(facts.zero_initialize_workgroup_memory == Some(true));
        let on_core = vk::PhysicalDeviceFeatures::default().robust_buffer_access(facts.robust_buffer_access);
        let prio = [1.0f32];
        let queue = [vk::DeviceQueueCreateInfo::default().queue_family_index(0).queue_priorities(&prio)];
        let mut info = vk::DeviceCreateInfo::default().queue_create_infos(&queue).enabled_features(&on_core);
        if facts.statistics {
            extensions.push(ash::khr::pipeline_executable_properties::NAME.as_ptr());
            info = info.push_next(&mut on_exec);
        }
        if robust2 {
            extensions.push(ash::ext::robustness2::NAME.as_ptr());
            info = info.push_next(&mut on_r2);
        }
        if image_robust {
            if !v13 {
                extensions.push(ash::ext::image_robustness::NAME.as_ptr());
            }
            info = info.push_next(&mut on_ir);
        }
        if zero_init {
            if !v13 {
                extensions.push(ash::khr::zero_initialize_workgroup_memory::NAME.as_ptr());
            }
            info = info.push_next(&mut on_zi);
        }
        info = info.enabled_extension_names(&extensions);
        // SAFETY: every chained struct and name outlives the call; the device is destroyed in Drop.
        let device = unsafe { instance.create_device(pd, &info, None) }
            .map_err(|e| failed("opening the device", e.to_string()))?;
        Ok((device, facts))
    }

    /// Compiles `spirv`'s `entry` into a compute pipeline over `bindings` (binding, uniform)
    /// in set 0 and returns what the driver reports of each executable (none where it does not
    /// implement the extension).
    pub fn statistics(&self, spirv: &[u32], entry: &str, bindings: &[(u32, bool)]) -> Result<Vec<Executable>> {
        let failed = |what: &'static str, e: vk::Result| {
            Error::from(GpuError::Failed { adapter: self.facts.name.clone(), what, message: format!("{entry}: {e}") })
        };
        let d = &self.device;
        let layout_bindings: Vec<_> = (bindings.iter())
            .map(|&(b, uniform)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(if uniform {
                        vk::DescriptorType::UNIFORM_BUFFER
                    } else {
                        vk::DescriptorType::STORAGE_BUFFER
                    })
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let name = std::ffi::CString::new(entry).expect("entry point names have no NUL");
        // SAFETY: each object is made from the live device and destroyed before return; the
        // pipeline is not used beyond its statistics.
        unsafe {
            let module = d
                .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(spirv), None)
                .map_err(|e| failed("vkCreateShaderModule", e))?;
            let set = d.create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(&layout_bindings),
                None,
            );
            let set = set.map_err(|e| failed("vkCreateDescriptorSetLayout", e))?;
            let sets = [set];
            let layout = d.create_pipeline_layout(&vk::PipelineLayoutCreateInfo::default().set_layouts(&sets), None);
            let layout = layout.map_err(|e| failed("vkCreatePipelineLayout", e))?;
            let stage = vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::COMPUTE)
                .module(module)
                .name(&name);
            let info = [vk::ComputePipelineCreateInfo::default()
                .flags(if self.executables.is_some() {
                    vk::PipelineCreateFlags::CAPTURE_STATISTICS_KHR
                } else {
                    vk::PipelineCreateFlags::empty()
                })
                .stage(stage)
                .layout(layout)];
            let pipeline = d
                .create_compute_pipelines(vk::PipelineCache::null(), &info, None)
                .map_err(|(_, e)| failed("compiling the pipeline", e));
            let out = pipeline.and_then(|p| {
                let r = self.read(p[0]).map_err(|e| failed("vkGetPipelineExecutableStatisticsKHR", e));
                d.destroy_pipeline(p[0], None);
                r
            });
            d.destroy_pipeline_layout(layout, None);
            d.destroy_descriptor_set_layout(set, None);
            d.destroy_shader_module(module, None);
            out
        }
    }

    /// # Safety
    /// `pipeline` is a live pipeline of this device, made with `CAPTURE_STATISTICS_KHR`.
    unsafe fn read(&self, pipeline: vk::Pipeline) -> std::result::Result<Vec<Executable>, vk::Result> {
        let Some(executables) = &self.executables else { return Ok(Vec::new()) };
        let props = unsafe {
            executables.get_pipeline_executable_properties(&vk::PipelineInfoKHR::default().pipeline(pipeline))
        }?;
        let mut out = Vec::new();
        for (i, p) in props.iter().enumerate() {
            let info = vk::PipelineExecutableInfoKHR::default().pipeline(pipeline).executable_index(i as u32);
            let stats = unsafe { executables.get_pipeline_executable_statistics(&info) }?;
            let statistics = (stats.iter())
                .map(|s| Statistic {
                    name: text(&s.name),
                    description: text(&s.description),
                    // SAFETY: the union's member is the one `format` names.
                    value: unsafe {
                        match s.format {
                            vk::PipelineExecutableStatisticFormatKHR::BOOL32 => Value::Bool(s.value.b32 != 0),
                            vk::PipelineExecutableStatisticFormatKHR::INT64 => Value::I64(s.value.i64),
                            vk::PipelineExecutableStatisticFormatKHR::FLOAT64 => Value::F64(s.value.f64),
                            _ => Value::U64(s.value.u64),
                        }
                    },
                })
                .collect();
            out.push(Executable { name: text(&p.name), statistics });
        }
        Ok(out)
    }
}

impl Drop for Compiler {
    fn drop(&mut self) {
        // SAFETY: every object made from the device was destroyed in `statistics`, and nothing
        // was submitted (RADV's null device has no queue to wait for).
        unsafe {
            self.device.destroy_device(None);
            self.instance.destroy_instance(None);
        }
    }
}
