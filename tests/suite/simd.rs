//! Every instruction set the CPU step is compiled for, and every thread count, gives the
//! portable build's bits: the same worlds stepped for thousands of steps on each path end with
//! the same weights and states, float for float, bit for bit (`model::simd`, docs/cpu.md).
//! Subnormal numbers are flushed to zero on every path (`model::fpu`).

use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::Backend;
use cumulearn::commands::bench::bench_batch;
use cumulearn::model::simd::Isa;
use cumulearn::records::{BlockMetrics, BlockSpec, WorldState};

/// Six worlds (the three conditions, twice), half of them from random initial weights, run
/// through a training block of 100 trials (several thousand steps each) and 10 test trials.
fn run(isa: Isa) -> (Vec<BlockMetrics>, Vec<WorldState>, Vec<f32>) {
    run_from(isa, |_| {})
}

/// As `run`, with the initial weights changed by `init` before the block.
fn run_from(isa: Isa, init: impl FnOnce(&mut Vec<f32>)) -> (Vec<BlockMetrics>, Vec<WorldState>, Vec<f32>) {
    let mut batch = bench_batch(6).expect("paper config");
    for (i, w) in batch.worlds.iter_mut().enumerate() {
        w.params.agent.init_weights = if i % 2 == 1 { 0.05 } else { 0.0 };
    }
    let mut b = CpuBackend::with_isa(batch.grids, batch.params(), isa);
    let (mut states, mut weights) = (b.states().unwrap(), b.weights().unwrap());
    init(&mut weights);
    // A fresh world is where a block starts (`load` takes states at a block's end).
    states.iter_mut().for_each(|s| s.block_done = 1);
    b.load(&states, &weights).unwrap();
    let m = b.run_block(BlockSpec { train_target: 100, test_trials: 10 }).expect("block");
    (m, b.states().unwrap(), b.weights().unwrap())
}

fn available() -> Vec<Isa> {
    Isa::ALL.into_iter().filter(|i| i.available()).collect()
}

/// What `avx2` and `avx512` give, each called only where the machine has its instruction set.
fn on_vector_isas<T>(avx2: impl Fn() -> T, avx512: impl Fn() -> T) -> Vec<(Isa, T)> {
    let run = |isa| match isa {
        Isa::Avx2 => Some((isa, avx2())),
        Isa::Avx512 => Some((isa, avx512())),
        Isa::Portable => None,
    };
    available().into_iter().filter_map(run).collect()
}

fn bits(x: &[f32]) -> Vec<u32> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn every_instruction_set_gives_the_portable_bits() {
    let (m0, s0, w0) = run(Isa::Portable);
    let steps: u32 = m0.iter().map(|m| m.train_steps).sum();
    assert!(steps > 6 * 2000, "only {steps} steps");
    // Flushed: without the flush about 2% of these weights end subnormal.
    if let Some(i) = w0.iter().position(|x| x.is_subnormal()) {
        panic!("weight {i} is subnormal ({:e}): the step did not flush", w0[i]);
    }
    let fast: Vec<Isa> = Isa::ALL.into_iter().filter(|i| *i != Isa::Portable && i.available()).collect();
    if fast.is_empty() {
        eprintln!("only the portable build runs on this machine: nothing to compare");
    }
    for isa in fast {
        let (m, s, w) = run(isa);
        assert_eq!(m, m0, "{}: metrics", isa.name());
        assert_eq!(bytemuck::cast_slice::<_, u32>(&s), bytemuck::cast_slice::<_, u32>(&s0), "{}: states", isa.name());
        let (a, b) = (bits(&w), bits(&w0));
        if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
            panic!("{}: weight {i} is {:e}, portable gives {:e}", isa.name(), w[i], w0[i]);
        }
    }
}

#[test]
fn names_parse_to_what_the_machine_runs_and_the_fastest_is_what_its_family_measured() {
    for isa in Isa::ALL {
        match Isa::named(isa.name()) {
            Ok(named) => assert!(named == isa && isa.available(), "{isa:?}"),
            Err(e) => {
                assert!(!isa.available(), "{isa:?}: {e}");
                assert!(e.to_string().contains("it has: portable"), "{e}");
            }
        }
    }
    let e = Isa::named("sse9").unwrap_err().to_string();
    assert!(e.contains("CUMULEARN_ISA=sse9") && e.contains("portable"), "{e}");
    // The policy, case by case, with the measurement it names: AVX-512 on AMD family 26
    // (Zen 5), AVX2 on 25 (Zen 4) and Intel (family 6), the portable build without AVX2.
    let zen5 = Some((true, 0x1a));
    let policy = [
        (zen5, Isa::Avx512, "Zen 5"),
        (Some((true, 0x19)), Isa::Avx2, "Zen 4"),
        (Some((false, 6)), Isa::Avx2, "Intel"),
    ];
    for (family, want, says) in policy {
        let (isa, why) = Isa::pick(true, true, family);
        assert!(isa == want && why.contains(says), "{family:?}: {isa:?}, {why}");
    }
    assert_eq!(Isa::pick(true, false, zen5), (Isa::Avx2, "AVX2, the widest vectors this CPU has"));
    assert_eq!(Isa::pick(false, false, zen5).0, Isa::Portable);
    // On this machine: its own features and family, and always one it can run.
    let (isa, why) = Isa::choice();
    assert_eq!(isa, Isa::pick(Isa::Avx2.available(), Isa::Avx512.available(), cumulearn::model::simd::cpu_family()).0);
    assert!(isa.available() && !why.is_empty() && Isa::fastest() == isa, "{isa:?}: {why}");
    #[cfg(target_arch = "x86_64")]
    assert_eq!(Isa::Avx2.available(), std::arch::is_x86_feature_detected!("avx2"));
}

/// Every zero initial weight replaced by a subnormal of either sign: read as zero (DAZ),
/// they change nothing the step computes, on every path. Each weight ends as in the run from
/// zeros, or (never written) as the subnormal it started as.
#[test]
fn subnormal_weights_read_as_zero_on_every_path() {
    let seed = |w: &mut Vec<f32>| {
        for (i, x) in w.iter_mut().enumerate().filter(|(_, x)| **x == 0.0) {
            let mantissa = 1 + (i as u32).wrapping_mul(7919) % 0x7f_ffff;
            *x = f32::from_bits(mantissa | (i as u32 & 1) << 31);
        }
    };
    let (m0, s0, w0) = run(Isa::Portable);
    for isa in available() {
        let (m, s, w) = run_from(isa, seed);
        let mut start = vec![0.0; w.len()];
        seed(&mut start);
        assert_eq!(m, m0, "{}: metrics", isa.name());
        assert_eq!(bytemuck::cast_slice::<_, u32>(&s), bytemuck::cast_slice::<_, u32>(&s0), "{}: states", isa.name());
        let mut untouched = 0;
        for i in 0..w.len() {
            // == : a flushed operand keeps its sign, so a zero may end as -0 where it was +0.
            let same = w[i] == w0[i] || (w0[i] == 0.0 && w[i].to_bits() == start[i].to_bits() && start[i] != 0.0);
            assert!(same, "{}: weight {i} is {:e}, from zeros {:e}", isa.name(), w[i], w0[i]);
            untouched += w[i].is_subnormal() as usize;
        }
        assert!(untouched > 0 && untouched < w.len() / 2, "{}: {untouched} weights kept their subnormal", isa.name());
    }
}

/// One thread or two: the same bits (worlds are independent; each worker sets the flush).
#[test]
fn every_thread_count_gives_the_same_bits() {
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run(Isa::fastest()))
    };
    let (m1, s1, w1) = on(1);
    let (m2, s2, w2) = on(3);
    assert_eq!(m1, m2);
    assert_eq!(bytemuck::cast_slice::<_, u32>(&s1), bytemuck::cast_slice::<_, u32>(&s2));
    assert_eq!(bytemuck::cast_slice::<_, u32>(&w1), bytemuck::cast_slice::<_, u32>(&w2));
}

/// The flush lasts only while a block runs: the thread that ran it is as it was.
#[test]
fn a_block_leaves_the_callers_environment_as_it_was() {
    use cumulearn::model::fpu;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| {
        assert!(!fpu::flushing());
        run(Isa::fastest());
        assert!(!fpu::flushing(), "the worker still flushes after the block");
    });
}

/// The overlap corrections' dot products (`Kernel::dot_shifted`, `rbf::overlap`) on each
/// vector path give the portable loop's bits, at every shift that shares a unit, at shifts
/// that share none and at wrapped ones, for factors from the codes and for zeros and
/// subnormals; and the portable loop is the sum over the shared units, in their order.
#[cfg(target_arch = "x86_64")]
#[test]
fn every_instruction_sets_overlap_dot_products_are_the_portable_bits() {
    use cumulearn::model::kernel::{Avx2, Avx512, Kernel, Portable};
    use cumulearn::model::rbf::dim;
    type Case = ([f32; 5], [f32; 5], usize);
    let mut cases: Vec<Case> = Vec::new();
    for k in 0..400u32 {
        let x = |j: u32| -7.0 + 14.0 * ((k * 7 + j * 13) % 1000) as f32 / 999.0;
        let (a, b) = (dim(x(0), -7.0, 7.0, 35).f, dim(x(1), -7.0, 7.0, 35).f);
        for shift in [-7isize, -5, -4, -3, -2, -1, 0, 1, 2, 3, 4, 5, 6, 1000, -65_535, 65_535] {
            cases.push((a, b, shift as usize));
        }
    }
    let odd = [0.0, f32::from_bits(1), f32::MIN_POSITIVE, f32::from_bits(0x007f_ffff), 1.0];
    for shift in 0..9usize {
        cases.push((odd, [odd[4], odd[3], odd[2], odd[1], odd[0]], shift.wrapping_sub(4)));
    }
    let want: Vec<u32> = cases.iter().map(|(a, b, s)| Portable.dot_shifted(a, b, *s).to_bits()).collect();
    // The portable loop: the shared units' products summed from 0 in a's order.
    for ((a, b, s), w) in cases.iter().zip(&want) {
        let shift = *s as isize as i64;
        let dot = (0..5i64)
            .filter(|i| (0..5).contains(&(i - shift)))
            .fold(0.0f32, |d, i| d + a[i as usize] * b[(i - shift) as usize]);
        assert_eq!(dot.to_bits(), *w, "portable: {a:?} {b:?} shift {shift}");
    }
    assert!(
        cases.iter().zip(&want).filter(|(_, w)| f32::from_bits(**w) > 0.0).count() > 3_000,
        "too few cases share units"
    );
    #[target_feature(enable = "avx2,fma")]
    fn avx2(cases: &[Case]) -> Vec<u32> {
        let k = Avx2::new();
        cases.iter().map(|(a, b, s)| k.dot_shifted(a, b, *s).to_bits()).collect()
    }
    #[target_feature(enable = "avx512f,avx512vl")]
    fn avx512(cases: &[Case]) -> Vec<u32> {
        let k = Avx512::new();
        cases.iter().map(|(a, b, s)| k.dot_shifted(a, b, *s).to_bits()).collect()
    }
    // SAFETY (both): `on_vector_isas` calls each only where the machine has it.
    let results = on_vector_isas(|| unsafe { avx2(&cases) }, || unsafe { avx512(&cases) });
    for (isa, got) in &results {
        if let Some(i) = (0..cases.len()).find(|&i| got[i] != want[i]) {
            panic!(
                "{}: {:?} gives {:e}, portable {:e}",
                isa.name(),
                cases[i],
                f32::from_bits(got[i]),
                f32::from_bits(want[i])
            );
        }
    }
    if results.is_empty() {
        eprintln!("only the portable build runs on this machine: nothing to compare");
    }
}

/// One case of a window's row coefficients (`Kernel::outer`) and read-outs (`add_last`): the
/// step's coefficients `c`, the last dimension's factors, the row sums and the read-outs before.
type RowCase<const N: usize> = ([f32; N], [f32; 5], [[f32; N]; 5], [f32; N]);

/// Each case's coefficients and read-outs, as bits, by `k`.
fn rows_by<K: cumulearn::model::kernel::Kernel, const N: usize>(k: K, cases: &[RowCase<N>]) -> Vec<u32> {
    let mut out = Vec::new();
    for (c, last, sums, before) in cases {
        let mut cf = [[0.0f32; N]; 5];
        k.store(k.outer(*c, last), &mut cf);
        let mut o = *before;
        k.add_last(k.load(sums), last, &mut o);
        out.extend(cf.as_flattened().iter().chain(&o).map(|x| x.to_bits()));
    }
    out
}

fn row_cases<const N: usize>() -> Vec<RowCase<N>> {
    // Every kind of value the step meets: both zeros, subnormals, the largest, signs.
    let pool = [0.0f32, -0.0, 1.0, -2.5, 0.3, f32::from_bits(1), -f32::MIN_POSITIVE, 3.0e38, -1.0e-20, 7.0, 0.5];
    let v = |k: usize| pool[k % pool.len()] * (1.0 + (k % 13) as f32 / 16.0);
    (0..500)
        .map(|k| {
            let c = std::array::from_fn(|j| v(k * 3 + j));
            let last = std::array::from_fn(|i| v(k * 5 + 2 * i + 1));
            let sums = std::array::from_fn(|i| std::array::from_fn(|j| v(k * 7 + i * N + j + 2)));
            (c, last, sums, std::array::from_fn(|j| v(k + j + 4)))
        })
        .collect()
}

#[test]
fn every_instruction_sets_row_coefficients_and_read_outs_are_the_portable_bits() {
    use cumulearn::model::kernel::{Avx2, Avx512, Portable};
    fn each<const N: usize>() -> usize {
        let cases = row_cases::<N>();
        let want = rows_by(Portable, &cases);
        // The portable reference is the loops as written: c_j f_i, and each f_i s_ij added in turn.
        let mut plain = Vec::new();
        for (c, last, sums, before) in &cases {
            let mut o = *before;
            (0..5).for_each(|i| (0..N).for_each(|j| o[j] += last[i] * sums[i][j]));
            plain.extend((0..5).flat_map(|i| (0..N).map(move |j| (c[j] * last[i]).to_bits())));
            plain.extend(o.iter().map(|x| x.to_bits()));
        }
        assert_eq!(want, plain, "portable, {N} read-outs");
        #[target_feature(enable = "avx2,fma")]
        fn avx2<const N: usize>(cases: &[RowCase<N>]) -> Vec<u32> {
            rows_by(Avx2::new(), cases)
        }
        #[target_feature(enable = "avx512f,avx512vl")]
        fn avx512<const N: usize>(cases: &[RowCase<N>]) -> Vec<u32> {
            rows_by(Avx512::new(), cases)
        }
        // SAFETY (both): `on_vector_isas` calls each only where the machine has it.
        let results = on_vector_isas(|| unsafe { avx2(&cases) }, || unsafe { avx512(&cases) });
        for (isa, got) in &results {
            if let Some(i) = (0..got.len()).find(|&i| got[i] != want[i]) {
                let per = 5 * N + N;
                panic!("{}, {N} read-outs: case {:?}, float {}", isa.name(), cases[i / per], i % per);
            }
        }
        results.len()
    }
    // The eye's 3 read-outs, the arm's 4 and a predictor's 1: a row of 15, 20 and 5 floats.
    let compared = each::<1>() + each::<3>() + each::<4>();
    if compared == 0 {
        eprintln!("only the portable build runs on this machine: nothing to compare");
    }
}
