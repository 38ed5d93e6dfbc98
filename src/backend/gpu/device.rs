//! The device: the adapter wgpu prefers, an opened device with its limits, compilation with
//! validation errors as `GpuError::Failed`, read-back, and the helpers GPU tests use (skipping
//! without an adapter, running one small kernel).

use super::{CPU_WORKGROUP_SIZE, WORKGROUP_SIZE};
use crate::error::GpuError;
use crate::{Error, Result};
use std::any::Any;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Set to 1 to make GPU tests fail instead of skipping when there is no adapter.
pub const REQUIRE_GPU_ENV: &str = "CUMULEARN_REQUIRE_GPU";

/// The adapter wgpu prefers (high performance), from `WGPU_BACKEND` or the primary backends.
pub fn adapter() -> Result<wgpu::Adapter> {
    quiet_probe();
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY),
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let options =
        wgpu::RequestAdapterOptions { power_preference: wgpu::PowerPreference::HighPerformance, ..Default::default() };
    pollster::block_on(instance.request_adapter(&options))
        .map_err(|e| Error::from(GpuError::NoAdapter { reason: e.to_string() }))
}

/// The largest device-local memory heap of a Vulkan adapter, in bytes (wgpu reports no
/// memory size; `vkGetPhysicalDeviceMemoryProperties` does); `None` on another API.
#[cfg(not(any(target_vendor = "apple", target_arch = "wasm32")))]
fn device_memory(adapter: &wgpu::Adapter) -> Option<u64> {
    // SAFETY: the guard borrows the live adapter; the query reads its physical device's
    // properties and changes nothing.
    let hal = unsafe { adapter.as_hal::<wgpu::hal::api::Vulkan>() }?;
    let props = unsafe {
        hal.shared_instance().raw_instance().get_physical_device_memory_properties(hal.raw_physical_device())
    };
    // VK_MEMORY_HEAP_DEVICE_LOCAL_BIT is bit 0.
    props.memory_heaps_as_slice().iter().filter(|h| h.flags.as_raw() & 1 != 0).map(|h| h.size).max()
}

#[cfg(any(target_vendor = "apple", target_arch = "wasm32"))]
fn device_memory(_: &wgpu::Adapter) -> Option<u64> {
    None
}

/// Mesa's Vulkan drivers look for a Wayland display while the adapters are enumerated and,
/// when `XDG_RUNTIME_DIR` is unset or not a directory (a headless machine, a batch job),
/// print "error: XDG_RUNTIME_DIR is invalid or not set in the environment." for every
/// instance: a user reads "error" before any work starts. Pointing the variable at a private
/// empty directory (`$TMPDIR/cumulearn-runtime-<uid>`, mode 0700) lets the lookup fail
/// quietly; a valid `XDG_RUNTIME_DIR` is left alone, and stderr is never redirected, so a real
/// adapter error still shows.
fn quiet_probe() {
    #[cfg(unix)]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            use std::os::unix::fs::{DirBuilderExt, MetadataExt};
            let valid = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
            if valid {
                return;
            }
            let uid = std::fs::metadata("/proc/self").map(|m| m.uid()).unwrap_or(0);
            let dir = std::env::temp_dir().join(format!("cumulearn-runtime-{uid}"));
            let made = std::fs::DirBuilder::new().mode(0o700).create(&dir);
            let ours = std::fs::metadata(&dir).is_ok_and(|m| m.is_dir() && m.uid() == uid);
            if made.is_ok() || ours {
                std::env::set_var("XDG_RUNTIME_DIR", &dir);
            }
        });
    }
}

/// The pipeline of `entry` in `module`; `layout: None` takes the layout from the shader.
pub fn compute_pipeline(
    device: &wgpu::Device,
    layout: Option<&wgpu::PipelineLayout>,
    module: &wgpu::ShaderModule,
    entry: &str,
) -> wgpu::ComputePipeline {
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout,
        module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    })
}

/// An opened device and what it is. Clones share the device, its queue and what `cached`
/// built on it.
#[derive(Clone)]
pub struct GpuDevice {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// The largest device-local memory heap, in bytes, where the API says (Vulkan) and the
    /// adapter is not the CPU.
    pub device_memory: Option<u64>,
    cache: Arc<Mutex<HashMap<String, Arc<dyn Any + Send + Sync>>>>,
}

impl GpuDevice {
    /// Opens the preferred adapter with all the limits it supports, and timestamp queries
    /// where it has them (for `GpuOptions::timing`).
    pub fn new() -> Result<GpuDevice> {
        let adapter = adapter()?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let desc = wgpu::DeviceDescriptor {
            label: Some("cumulearn"),
            required_limits: limits.clone(),
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc)).map_err(|e| GpuError::Failed {
            adapter: info.name.clone(),
            what: "opening the device",
            message: e.to_string(),
        })?;
        // A CPU adapter's memory is the host's, which the host's check judges (llvmpipe reports
        // a heap of 2 GiB and allocates past it).
        let device_memory = device_memory(&adapter).filter(|_| info.device_type != wgpu::DeviceType::Cpu);
        Ok(GpuDevice { device, queue, info, limits, device_memory, cache: Default::default() })
    }

    /// What `build` makes for `key`, built once per device: every backend of a grid and
    /// kernel on this device (or a clone of it) shares one compiled shader, whatever its
    /// number of worlds.
    pub fn cached<T: Any + Clone + Send + Sync>(&self, key: &str, build: impl FnOnce() -> Result<T>) -> Result<T> {
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = cache.get(key).and_then(|v| v.downcast_ref::<T>()) {
            return Ok(t.clone());
        }
        let t = build()?;
        cache.insert(key.to_string(), Arc::new(t.clone()));
        Ok(t)
    }

    /// How many things `cached` has built on this device.
    pub fn cached_builds(&self) -> usize {
        self.cache.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// This adapter's failure at `what`.
    pub fn failed(&self, what: &'static str, message: String) -> Error {
        GpuError::Failed { adapter: self.info.name.clone(), what, message }.into()
    }

    /// Adapter name, driver and graphics API, for logs.
    pub fn describe(&self) -> String {
        let i = &self.info;
        let memory =
            self.device_memory.map(|b| format!(", {:.1} GB device memory", b as f64 / 1e9)).unwrap_or_default();
        format!("{} (driver {} {}, {:?}{memory})", i.name, i.driver, i.driver_info, i.backend)
    }

    /// Workgroup size for this adapter (see `CPU_WORKGROUP_SIZE`).
    pub fn workgroup_size(&self) -> u32 {
        if self.info.device_type == wgpu::DeviceType::Cpu {
            CPU_WORKGROUP_SIZE
        } else {
            WORKGROUP_SIZE
        }
    }

    /// Compiles WGSL, turning validation errors into `GpuError::Failed` instead of a panic.
    pub fn compile<T>(&self, what: &str, build: impl FnOnce(&wgpu::Device) -> T) -> Result<T> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = build(&self.device);
        match pollster::block_on(scope.pop()) {
            None => Ok(out),
            Some(e) => Err(self.failed("compiling a shader", format!("{what} is not valid: {e}"))),
        }
    }

    /// Waits for the queue, then copies `size` bytes of `src` from `offset` back to the host.
    pub fn read(&self, src: &wgpu::Buffer, offset: u64, size: u64) -> Result<Vec<u8>> {
        if size == 0 {
            return Ok(Vec::new());
        }
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, offset, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| self.failed("waiting for the device", e.to_string()))?;
        rx.recv()
            .expect("map_async calls back during poll")
            .map_err(|e| self.failed("reading back a buffer", e.to_string()))?;
        let data = slice.get_mapped_range().map_err(|e| self.failed("reading back a buffer", e.to_string()))?.to_vec();
        staging.unmap();
        Ok(data)
    }
}

/// Refuses a batch of `n` worlds of `per_world` device bytes each where they exceed the
/// adapter's largest device-local heap (`heap`, where known), naming it and the largest
/// batch that fits; asked before any buffer is made.
pub fn check_device_memory(n: usize, per_world: u64, heap: Option<u64>, adapter: &str) -> Result<()> {
    let Some(heap) = heap else { return Ok(()) };
    let need = (n as u64).saturating_mul(per_world);
    if need <= heap {
        return Ok(());
    }
    Err(GpuError::Limit {
        limit: "device memory",
        message: format!(
            "a batch of {n} worlds needs {need} bytes of device memory ({per_world} per world), more than the {heap} bytes of {adapter}'s largest device-local heap; the largest batch that fits is {} worlds",
            heap / per_world.max(1)
        ),
    }
    .into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_past_the_device_memory_is_refused_naming_it_and_the_largest_batch() {
        assert!(check_device_memory(1000, 100_000, Some(100_000_000), "A").is_ok());
        assert!(check_device_memory(1_000_000, 100_000, None, "A").is_ok(), "unknown memory: not judged");
        let e = check_device_memory(1001, 100_000, Some(100_000_000), "GPU X").unwrap_err().to_string();
        assert!(
            e.contains("needs 100100000 bytes of device memory") && e.contains("GPU X's largest device-local heap"),
            "{e}"
        );
        assert!(e.ends_with("the largest batch that fits is 1000 worlds"), "{e}");
    }
}
