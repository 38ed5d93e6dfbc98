//! The operations a wave executes per world-step, counted on naga's IR of an entry point: each
//! statement and each emitted operation weighted by how often it runs. Loops run their trip
//! counts (constant bounds, evaluated through calls, such as `net.outs` of `eye_net()`; a
//! stated count for the others), and a branch runs where a lane takes it: both arms where a
//! condition has no stated frequency (lanes that differ run both, as a wave does), else
//! `p` and `1 - p` for the conditions the lead's data decides, measured from a CPU run
//! (`frequencies::measured`); and where they go, by function (`Tally::functions`). docs/gpu.md, "Executed operations per world-step".
//!
//! What it counts is the IR's: an operation is one load, arithmetic, comparison, select,
//! conversion, built-in function or dynamic index; a store, barrier, atomic or branch is one
//! too; composing, swizzling, constant indices and naming values are none. It does not see
//! what the driver does to the code (a sigmoid's several ISA instructions, address arithmetic,
//! index clamps, scalar against vector registers, waits).

use crate::error::GpuError;
use crate::{Error, Result};
use naga::{Expression as E, Handle, Literal, Statement as S};
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// How often what the IR cannot say runs: by the source text of a branch's condition (spaces
/// ignored), the probability that a wave reaching it takes its first arm; by the source text
/// of a loop's bound or the name of its function (the only key of a `loop` with no bound to
/// read), its trip count.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Weights {
    pub branches: Vec<(String, f64)>,
    pub loops: Vec<(String, f64)>,
}

/// A count and what it assumed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tally {
    /// Operations the entry point executes, weighted.
    pub ops: f64,
    /// The conditions with two non-empty arms and no stated frequency: both arms counted.
    pub both_arms: BTreeSet<String>,
    /// Where the operations go: by function (the entry point's own by its name).
    pub functions: BTreeMap<String, Share>,
}

/// A function's part of a count: the operations of its own statements, and those with the
/// calls it makes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Share {
    pub own: f64,
    pub total: f64,
}

impl Tally {
    /// The functions by their operations with their calls, most first (the entry point first).
    pub fn by_total(&self) -> Vec<(&str, Share)> {
        let mut v: Vec<(&str, Share)> = self.functions.iter().map(|(n, s)| (n.as_str(), *s)).collect();
        v.sort_by(|a, b| b.1.total.total_cmp(&a.1.total).then(a.0.cmp(b.0)));
        v
    }

    /// Every count divided by `n` (a dispatch's count per world-step).
    pub fn per(mut self, n: f64) -> Tally {
        self.ops /= n;
        for s in self.functions.values_mut() {
            s.own /= n;
            s.total /= n;
        }
        self
    }
}

/// What a walk gathers besides its count: the both-armed conditions and the functions' shares.
struct Acc<'a> {
    both: &'a mut BTreeSet<String>,
    functions: &'a mut BTreeMap<String, Share>,
}

fn squeeze(s: &str) -> String {
    s.chars().filter(|c| !c.is_whitespace()).collect()
}

/// A value known before the shader runs, or a struct of them.
#[derive(Clone, Debug, PartialEq)]
enum Known {
    U32(u32),
    Bool(bool),
    Struct(Vec<Option<Known>>),
}

/// Each call's result expression, the function and arguments of the call.
type Calls<'a> = HashMap<Handle<E>, (Handle<naga::Function>, &'a [Handle<E>])>;

/// A function as one call runs it: its arguments are expressions of the caller's frame.
struct Frame<'a> {
    f: &'a naga::Function,
    args: &'a [Handle<E>],
    parent: Option<&'a Frame<'a>>,
    calls: Calls<'a>,
}

impl<'a> Frame<'a> {
    fn new(f: &'a naga::Function, args: &'a [Handle<E>], parent: Option<&'a Frame<'a>>) -> Self {
        fn calls<'b>(b: &'b naga::Block, out: &mut Calls<'b>) {
            for st in b.iter() {
                match st {
                    S::Call { function, arguments, result: Some(r) } => {
                        out.insert(*r, (*function, arguments.as_slice()));
                    }
                    S::Block(b) => calls(b, out),
                    S::If { accept, reject, .. } => {
                        calls(accept, out);
                        calls(reject, out);
                    }
                    S::Loop { body, continuing, .. } => {
                        calls(body, out);
                        calls(continuing, out);
                    }
                    S::Switch { cases, .. } => cases.iter().for_each(|c| calls(&c.body, out)),
                    _ => {}
                }
            }
        }
        let mut map = HashMap::new();
        calls(&f.body, &mut map);
        Frame { f, args, parent, calls: map }
    }
}

/// The counter over one module and the WGSL it was parsed from.
pub struct Counter<'a> {
    m: &'a naga::Module,
    source: &'a str,
    weights: &'a Weights,
}

impl<'a> Counter<'a> {
    pub fn new(m: &'a naga::Module, source: &'a str, weights: &'a Weights) -> Self {
        Counter { m, source, weights }
    }

    /// The weighted operations of entry point `entry`.
    pub fn entry(&self, entry: &str) -> Result<Tally> {
        let e = (self.m.entry_points.iter().find(|e| e.name == entry))
            .ok_or_else(|| failed(format!("no entry point `{entry}`")))?;
        let frame = Frame::new(&e.function, &[], None);
        let mut t = Tally::default();
        let mut acc = Acc { both: &mut t.both_arms, functions: &mut t.functions };
        t.ops = self.block(&frame, &e.function.body, 1.0, &mut acc)?;
        t.functions.entry(e.function.name.clone().unwrap_or_default()).or_default().total = t.ops;
        Ok(t)
    }

    fn text(&self, f: &naga::Function, e: Handle<E>) -> String {
        let span = f.expressions.get_span(e);
        span.to_range().and_then(|r| self.source.get(r)).map(squeeze).unwrap_or_default()
    }

    /// The operations of `b` in frame `fr`, which runs `scale` times per run of the entry point
    /// (the weight its shares in `acc` get).
    fn block(&self, fr: &Frame, b: &naga::Block, scale: f64, acc: &mut Acc) -> Result<f64> {
        let mut n = 0.0;
        let mut own = 0.0;
        for (at, st) in b.iter().enumerate() {
            n += match st {
                S::Emit(range) => {
                    let c: f64 = range.clone().map(|h| op_cost(&fr.f.expressions[h])).sum();
                    own += c;
                    c
                }
                S::Block(b) => self.block(fr, b, scale, acc)?,
                S::If { condition, accept, reject } => {
                    if let Some(Known::Bool(c)) = self.eval(fr, *condition) {
                        self.block(fr, if c { accept } else { reject }, scale, acc)?
                    } else {
                        let text = self.text(fr.f, *condition);
                        let stated = self.weights.branches.iter().find(|(c, _)| squeeze(c) == text).map(|w| w.1);
                        let (pa, pr) = match stated {
                            Some(p) => (p, 1.0 - p),
                            None => {
                                if !accept.is_empty() && !reject.is_empty() && !is_loop_check(accept, reject) {
                                    acc.both.insert(text);
                                }
                                (1.0, 1.0)
                            }
                        };
                        own += 1.0;
                        1.0 + pa * self.block(fr, accept, scale * pa, acc)?
                            + pr * self.block(fr, reject, scale * pr, acc)?
                    }
                }
                S::Loop { body, continuing, .. } => {
                    let trips = self.trips(fr, body, b.iter().take(at)).map_err(|e| {
                        let span = b.span_iter().nth(at).and_then(|(_, sp)| sp.to_range());
                        let line = span.as_ref().map(|r| self.source[..r.start].lines().count()).unwrap_or(0);
                        let text = span.and_then(|r| self.source.get(r)).unwrap_or("").lines().next().unwrap_or("");
                        failed(format!("{e}, at line {line} of the assembled WGSL, `{}`", text.trim()))
                    })?;
                    let s = scale * trips;
                    trips * (self.block(fr, body, s, acc)? + self.block(fr, continuing, s, acc)?)
                }
                S::Switch { cases, .. } => {
                    let mut c = 1.0;
                    own += 1.0;
                    for case in cases {
                        c += self.block(fr, &case.body, scale, acc)?;
                    }
                    c
                }
                S::Call { function, arguments, .. } => {
                    let g = &self.m.functions[*function];
                    let inner = Frame::new(g, arguments, Some(fr));
                    let c = self.block(&inner, &g.body, scale, acc)?;
                    acc.functions.entry(g.name.clone().unwrap_or_default()).or_default().total += scale * c;
                    c
                }
                S::Break | S::Continue | S::Return { .. } | S::Kill => 0.0,
                _ => {
                    own += 1.0;
                    1.0
                }
            };
        }
        acc.functions.entry(fr.f.name.clone().unwrap_or_default()).or_default().own += scale * own;
        Ok(n)
    }

    /// The trip count of a loop whose body starts `if i < N {} else { break }` (WGSL's `for`;
    /// or `i < N && ...`): N less i's first value where both are known, else the count stated
    /// for N's text.
    fn trips<'b>(
        &self,
        fr: &Frame,
        body: &naga::Block,
        before: impl DoubleEndedIterator<Item = &'b S>,
    ) -> std::result::Result<f64, String> {
        let check = body.iter().find_map(|s| match s {
            S::If { condition, accept, reject } if is_loop_check(accept, reject) => Some(*condition),
            _ => None,
        });
        let Some(cond) = check else {
            // A `loop` that breaks where it may: the count stated for its function.
            let name = fr.f.name.as_deref().unwrap_or("");
            return (self.weights.loops.iter().find(|(b, _)| b == name).map(|w| w.1))
                .ok_or_else(|| format!("no trip count for the `loop` of `{name}`: state one in the weights"));
        };
        // `i < N && more`, which naga writes as an `if i < N` that sets a variable the check
        // reads: N bounds it (the rest may end it sooner, as the weights say).
        let less = |c: Handle<E>| matches!(fr.f.expressions[c], E::Binary { op: naga::BinaryOperator::Less, .. });
        let cond = match fr.f.expressions[cond] {
            E::Load { .. } => (body.iter())
                .find_map(|s| match s {
                    S::If { condition, .. } if less(*condition) => Some(*condition),
                    _ => None,
                })
                .unwrap_or(cond),
            _ => cond,
        };
        let E::Binary { op: naga::BinaryOperator::Less, left, right } = fr.f.expressions[cond] else {
            return Err(format!("a loop bounded by `{}`, not `i < N`", self.text(fr.f, cond)));
        };
        // i's first value: its initializer, or (a variable declared in a loop's body) the
        // store before the loop.
        let first = match fr.f.expressions[left] {
            E::Load { pointer } => match fr.f.expressions[pointer] {
                E::LocalVariable(v) => fr.f.local_variables[v].init.or_else(|| {
                    before.rev().find_map(|s| match s {
                        S::Store { pointer: p, value } if *p == pointer => Some(*value),
                        _ => None,
                    })
                }),
                _ => None,
            },
            _ => None,
        }
        .and_then(|i| self.eval(fr, i));
        if let (Some(Known::U32(n)), Some(Known::U32(i))) = (self.eval(fr, right), first) {
            return Ok(n.saturating_sub(i) as f64);
        }
        let (bound, name) = (self.text(fr.f, right), fr.f.name.as_deref().unwrap_or(""));
        (self.weights.loops.iter().find(|(b, _)| squeeze(b) == bound || b == name).map(|w| w.1)).ok_or_else(|| {
            format!("no trip count for the loop of `{name}` bounded by `{bound}`: state one in the weights")
        })
    }

    fn eval(&self, fr: &Frame, e: Handle<E>) -> Option<Known> {
        match &fr.f.expressions[e] {
            E::FunctionArgument(i) => self.eval(fr.parent?, fr.args[*i as usize]),
            E::AccessIndex { base, index } => match self.eval(fr, *base)? {
                Known::Struct(v) => v.get(*index as usize).cloned().flatten(),
                _ => None,
            },
            E::Compose { components, .. } => {
                Some(Known::Struct(components.iter().map(|c| self.eval(fr, *c)).collect()))
            }
            E::CallResult(_) => {
                let (function, args) = fr.calls.get(&e)?;
                let g = &self.m.functions[*function];
                let value = g.body.iter().find_map(|s| match s {
                    S::Return { value } => *value,
                    _ => None,
                })?;
                self.eval(&Frame::new(g, args, Some(fr)), value)
            }
            E::Binary { op, left, right } => binary(*op, self.eval(fr, *left)?, self.eval(fr, *right)?),
            E::Unary { op: naga::UnaryOperator::LogicalNot, expr } => match self.eval(fr, *expr)? {
                Known::Bool(b) => Some(Known::Bool(!b)),
                _ => None,
            },
            other => self.global(other),
        }
    }

    fn global(&self, e: &E) -> Option<Known> {
        match e {
            E::Literal(Literal::U32(n)) => Some(Known::U32(*n)),
            E::Literal(Literal::Bool(b)) => Some(Known::Bool(*b)),
            E::Constant(c) => self.global(&self.m.global_expressions[self.m.constants[*c].init]),
            _ => None,
        }
    }
}

fn binary(op: naga::BinaryOperator, a: Known, b: Known) -> Option<Known> {
    use naga::BinaryOperator as B;
    let (Known::U32(a), Known::U32(b)) = (a, b) else { return None };
    Some(match op {
        B::Add => Known::U32(a.wrapping_add(b)),
        B::Subtract => Known::U32(a.wrapping_sub(b)),
        B::Multiply => Known::U32(a.wrapping_mul(b)),
        B::Less => Known::Bool(a < b),
        B::Equal => Known::Bool(a == b),
        _ => return None,
    })
}

/// WGSL's `for` check: `if cond {} else { break }`.
fn is_loop_check(accept: &naga::Block, reject: &naga::Block) -> bool {
    accept.is_empty() && matches!(reject.first(), Some(S::Break))
}

/// One operation for what a register or memory access does, none for naming values.
fn op_cost(e: &E) -> f64 {
    match e {
        E::Load { .. }
        | E::Binary { .. }
        | E::Unary { .. }
        | E::Select { .. }
        | E::Math { .. }
        | E::As { .. }
        | E::Relational { .. }
        | E::Derivative { .. }
        | E::Access { .. }
        | E::ArrayLength(_)
        | E::ImageSample { .. }
        | E::ImageLoad { .. }
        | E::ImageQuery { .. } => 1.0,
        _ => 0.0,
    }
}

fn failed(message: String) -> Error {
    Error::from(GpuError::Failed { adapter: "naga".into(), what: "counting executed operations", message })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(wgsl: &str, weights: &Weights) -> Tally {
        let m = naga::front::wgsl::parse_str(wgsl).unwrap();
        Counter::new(&m, wgsl, weights).entry("main").unwrap()
    }

    const SHADER: &str = "
        struct Net { off: u32, outs: u32 }
        const OUTS: u32 = 3u;
        @group(0) @binding(0) var<storage, read_write> w: array<f32>;
        var<private> flag: u32;
        fn net() -> Net { return Net(flag, OUTS); }
        fn add(n: Net) {
            for (var j = 0u; j < n.outs; j++) {
                w[j] = w[j] + 1.0;
            }
        }
        @compute @workgroup_size(32)
        fn main(@builtin(local_invocation_index) l: u32) {
            add(net());
            if flag == 7u {
                w[0] = 2.0;
            } else {
                w[1] = 3.0;
                w[2] = 4.0;
            }
            for (var k = 1u; k < flag; k++) {
                w[k] = 0.0;
            }
        }";

    #[test]
    fn loops_run_their_trip_counts_and_branches_their_stated_frequencies() {
        let loops = vec![("flag".to_string(), 10.0)];
        // net(): its load of flag (composing is none). add: 3 trips (OUTS, through net()'s
        // result) of the check (load j, compare: 2 + the if 1), the store's load of j,
        // access, load, add, load j, access, the store (7), the continuing's load, add, store (3).
        let add = 1.0 + 3.0 * (3.0 + 7.0 + 3.0);
        // The if: load flag, compare, the if; its arms: one store, or two.
        let branch = |p: f64| 3.0 + p * 1.0 + (1.0 - p) * 2.0;
        // The second loop: its check loads k and flag (4 in all with the if), the store's
        // load of k, access and store (3), the continuing's 3; 10 trips less its first value 1
        // is not known, so the stated 10.
        let tail = 10.0 * (4.0 + 3.0 + 3.0);
        let w = Weights { branches: vec![("flag == 7u".into(), 0.25)], loops: loops.clone() };
        let t = count(SHADER, &w);
        assert_eq!(t.ops, add + branch(0.25) + tail);
        assert!(t.both_arms.is_empty());
        // Without a frequency both arms count, and the counter says which branch it was.
        let t = count(SHADER, &Weights { branches: vec![], loops });
        assert_eq!(t.ops, add + 3.0 + 1.0 + 2.0 + tail);
        assert_eq!(t.both_arms.iter().collect::<Vec<_>>(), ["flag==7u"]);
    }

    #[test]
    fn each_function_has_its_own_operations_and_those_with_its_calls() {
        let loops = vec![("flag".to_string(), 10.0)];
        let t = count(SHADER, &Weights { branches: vec![("flag == 7u".into(), 0.25)], loops });
        let share = |n: &str| t.functions[n];
        // net(): its load of flag; add: its 3 trips of 13 (above), called once.
        assert_eq!(share("net"), Share { own: 1.0, total: 1.0 });
        assert_eq!(share("add"), Share { own: 39.0, total: 39.0 });
        // main: all of it, and its own the rest.
        assert_eq!(share("main").total, t.ops);
        assert_eq!(share("main").own, t.ops - 40.0);
        assert_eq!(t.by_total().iter().map(|f| f.0).collect::<Vec<_>>(), ["main", "add", "net"]);
        // Per world-step of a dispatch of 4: every share a quarter.
        let q = t.clone().per(4.0);
        assert_eq!((q.ops, q.functions["add"].own), (t.ops / 4.0, 39.0 / 4.0));
    }

    #[test]
    fn a_loop_without_a_known_or_stated_bound_is_an_error_that_names_it() {
        let m = naga::front::wgsl::parse_str(SHADER).unwrap();
        let e = Counter::new(&m, SHADER, &Weights::default()).entry("main").unwrap_err();
        assert!(e.to_string().contains("bounded by `flag`"), "{e}");
    }
}
