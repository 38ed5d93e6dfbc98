//! `cumulearn check --compiler`: what the GPU's own compiler made of every kernel, from its
//! driver (`backend::gpu::compiler`: raw Vulkan, `VK_KHR_pipeline_executable_properties`).
//! RADV reports registers, spills, scratch, waves per SIMD, instruction counts and ACO's
//! latency estimates; another driver whatever it reports. A table on stdout and a CSV, one
//! row per kernel, variant and entry point, each statistic named as the driver names it
//! (docs/gpu.md, "The compiler's statistics").

use crate::backend::gpu::compiler::{Compiler, Executable, Value};
use crate::backend::gpu::executed::Tally;
use crate::backend::gpu::frequencies;
use crate::backend::gpu::spirv::{naga_options, DeviceFacts, Module};
use crate::backend::gpu::{
    shader_source, GpuKernel, GpuVariant, CPU_STEPS_PER_DISPATCH, CPU_WORKGROUP_SIZE, STEPS_PER_DISPATCH,
    WORKGROUP_SIZE,
};
use crate::experiment::config::Config;
use crate::{Error, Result};
use std::fmt::Write as _;
use std::path::PathBuf;

/// What to compile and where the CSV goes.
#[derive(Clone, Debug)]
pub struct CompilerOptions {
    /// The kernels, each in every variant of `variants`.
    pub kernels: Vec<GpuKernel>,
    pub variants: Vec<GpuVariant>,
    /// Where to write the CSV (overwritten); none: the table alone.
    pub csv: Option<PathBuf>,
}

/// The options of `check --compiler[=CSV] [--gpu-kernel K]`: the kernels named (none: both),
/// each as the backend runs it by default (`GpuVariant::default`), the CSV where a path is
/// given.
pub fn options(kernels: Vec<GpuKernel>, csv: Option<PathBuf>) -> CompilerOptions {
    let kernels = if kernels.is_empty() { vec![GpuKernel::Invocation, GpuKernel::Workgroup] } else { kernels };
    CompilerOptions { kernels, variants: vec![GpuVariant::default()], csv }
}

/// One pipeline: a kernel's entry point in a variant, and what the driver said of it.
#[derive(Clone, Debug)]
pub struct Row {
    pub kernel: GpuKernel,
    pub variant: GpuVariant,
    pub entry: String,
    /// The SPIR-V's size in bytes.
    pub spirv_bytes: usize,
    /// `run_steps`' operations per world-step, counted on naga's IR (`executed`): a wave's in
    /// the workgroup kernel (one world a wave), an invocation's in the invocation kernel.
    pub executed: Option<Tally>,
    pub executable: Executable,
}

impl Row {
    /// The executed operations per world-step, rounded to a whole one (empty where not counted).
    pub fn executed_ops(&self) -> String {
        self.executed.as_ref().map(|t| format!("{:.0}", t.ops)).unwrap_or_default()
    }

    /// The value of the statistic the driver calls `name`.
    pub fn get(&self, name: &str) -> Option<Value> {
        self.executable.statistics.iter().find(|s| s.name == name).map(|s| s.value)
    }
}

/// The device and a row for each pipeline's executables.
#[derive(Clone, Debug)]
pub struct CompilerReport {
    pub device: DeviceFacts,
    pub rows: Vec<Row>,
}

/// The first columns of the CSV, before the statistics.
pub const KEY_COLUMNS: [&str; 7] =
    ["device", "kernel", "variant", "entry_point", "executable", "spirv_bytes", EXECUTED];

/// The column of the executed operations per world-step (`run_steps` alone).
pub const EXECUTED: &str = "IR operations per world-step";

/// Blocks of the CPU run that measures the step's branch frequencies (`frequencies::measured`).
const MEASURED_BLOCKS: u32 = 2;

/// Compiles every kernel, variant and entry point on the device wgpu would prefer, with the
/// paper's grids and the workgroup size the backend takes on that device, and writes the CSV.
pub fn run(o: &CompilerOptions) -> Result<CompilerReport> {
    let compiler = Compiler::open()?;
    let facts = compiler.facts.clone();
    let options = naga_options(&facts, DeviceFacts::instance_debug());
    let wg = if facts.cpu { CPU_WORKGROUP_SIZE } else { WORKGROUP_SIZE };
    let grids = Config::paper().grids;
    let steps = if facts.cpu { CPU_STEPS_PER_DISPATCH } else { STEPS_PER_DISPATCH };
    let weights = frequencies::measured(MEASURED_BLOCKS, steps);
    let mut rows = Vec::new();
    for &kernel in &o.kernels {
        for &variant in &o.variants {
            let module =
                Module::parse(&format!("the {kernel} kernel, {variant}"), &shader_source(&grids, kernel, variant, wg))?;
            let bindings = module.bindings();
            for entry in module.entry_points() {
                let spirv = module.spirv(&options, &entry, variant.runtime_checks())?;
                let executed = (entry == "run_steps")
                    .then(|| module.executed(&entry, &weights))
                    .transpose()?
                    .map(|t| t.per(f64::from(steps)));
                let mut executables = compiler.statistics(&spirv, &entry, &bindings)?;
                if executables.is_empty() {
                    // Compiled, with nothing reported: a row without statistics.
                    executables.push(Executable { name: String::new(), statistics: Vec::new() });
                }
                for executable in executables {
                    let (entry, spirv_bytes, executed) = (entry.clone(), spirv.len() * 4, executed.clone());
                    rows.push(Row { kernel, variant, entry, spirv_bytes, executed, executable });
                }
            }
        }
    }
    let report = CompilerReport { device: facts, rows };
    if let Some(path) = &o.csv {
        report.write_csv(path)?;
    }
    Ok(report)
}

impl CompilerReport {
    /// Every statistic's name, in the order the driver first reports them.
    pub fn statistics(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for s in self.rows.iter().flat_map(|r| &r.executable.statistics) {
            if !names.contains(&s.name) {
                names.push(s.name.clone());
            }
        }
        names
    }

    /// The device, as the CSV's first column names it.
    pub fn device_name(&self) -> String {
        format!("{} ({} {})", self.device.name, self.device.driver, self.device.driver_info)
    }

    pub fn write_csv(&self, path: &std::path::Path) -> Result<()> {
        let err = |e: std::io::Error| Error::Write { path: path.to_path_buf(), source: e };
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(err)?;
        }
        let mut w = csv::Writer::from_path(path).map_err(|e| err(std::io::Error::other(e)))?;
        let names = self.statistics();
        let header = KEY_COLUMNS.iter().map(|s| s.to_string()).chain(names.iter().cloned());
        w.write_record(header).map_err(|e| err(std::io::Error::other(e)))?;
        let device = self.device_name();
        for r in &self.rows {
            let key = [
                device.clone(),
                r.kernel.to_string(),
                r.variant.to_string(),
                r.entry.clone(),
                r.executable.name.clone(),
                r.spirv_bytes.to_string(),
                r.executed_ops(),
            ];
            let stats = names.iter().map(|n| r.get(n).map(|v| v.to_string()).unwrap_or_default());
            w.write_record(key.into_iter().chain(stats)).map_err(|e| err(std::io::Error::other(e)))?;
        }
        w.flush().map_err(err)
    }

    /// A table with a column per pipeline and a row per statistic (a driver reports a score of
    /// them, too many for a line each pipeline).
    pub fn table(&self) -> String {
        let mut s = format!("compiler statistics on {}\n", self.device_name());
        if !self.device.statistics {
            s.push_str("every pipeline compiled; the driver reports no statistics (it does not implement VK_KHR_pipeline_executable_properties)\n");
        }
        let head: Vec<String> = (self.rows.iter())
            .map(|r| {
                let v = if self.rows.iter().any(|o| o.variant != r.variant) {
                    format!(" {}", r.variant)
                } else {
                    String::new()
                };
                format!("{}{v} {}", r.kernel, r.entry)
            })
            .collect();
        let mut lines: Vec<Vec<String>> = vec![std::iter::once("statistic".to_string()).chain(head).collect()];
        let executed = self.rows.iter().map(|r| Some(r.executed_ops()).filter(|s| !s.is_empty()).unwrap_or("-".into()));
        lines.push(std::iter::once(EXECUTED.to_string()).chain(executed).collect());
        for name in self.statistics() {
            let cells = self.rows.iter().map(|r| r.get(&name).map(|v| v.to_string()).unwrap_or_else(|| "-".into()));
            lines.push(std::iter::once(name.clone()).chain(cells).collect());
        }
        let widths: Vec<usize> =
            (0..lines[0].len()).map(|c| lines.iter().map(|l| l[c].chars().count()).max().unwrap_or(0)).collect();
        for l in &lines {
            let cells: Vec<String> = (l.iter().zip(&widths).enumerate())
                .map(|(c, (x, &w))| if c == 0 { format!("{x:<w$}") } else { format!("{x:>w$}") })
                .collect();
            writeln!(s, "{}", cells.join("  ").trim_end()).expect("writing to a String");
        }
        // One breakdown a pipeline, whatever the executables the driver reports of it.
        let mut seen = Vec::new();
        for r in &self.rows {
            if let (Some(t), false) = (&r.executed, seen.contains(&(r.kernel, r.variant, &r.entry))) {
                seen.push((r.kernel, r.variant, &r.entry));
                s.push_str(&breakdown(&format!("{} {}", r.kernel, r.entry), t));
            }
        }
        s
    }
}

/// The functions that execute the most of a world-step's operations (`BREAKDOWN` of them),
/// each with its calls and on its own.
pub fn breakdown(what: &str, t: &Tally) -> String {
    let mut s = format!("{what}: {EXECUTED} {:.0}, by function (with its calls / its own)\n", t.ops);
    for (name, share) in t.by_total().into_iter().take(BREAKDOWN) {
        writeln!(s, "  {name:<24} {:>9.0} {:>9.0}", share.total, share.own).expect("writing to a String");
    }
    s
}

/// The functions `check --compiler` lists for each count.
pub const BREAKDOWN: usize = 20;
