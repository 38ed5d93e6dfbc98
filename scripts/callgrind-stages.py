"""The instructions of a shipped (not profiling) build's step, stage by stage, from callgrind.

The step is one inlined function per instruction set (`simd::x86::run_block_avx2`, ...), so
callgrind's function totals cannot split it. This reads callgrind's per-instruction counts
(`--dump-instr=yes`) of that function and asks the binary's line tables (`addr2line -i`,
binutils) which source lines each instruction was inlined from: the outermost `stage!(name,
..)` of src/model/step.rs on that chain names its stage (the profiling build's stages,
`model::profile::STAGES`); an instruction under no mark is bookkeeping; a call out of line
counts where it is called from, but for those the step calls out of line from between its
marks (`reinforcement::signal` and `track_errors` reinforce, `world::apply` act, in builds
that did not inline them). Within a stage it tells apart the row kernels (`Kernel::add_rows`,
`scatter_rows` and their loads and stores), the overlap corrections' dot products
(`Kernel::dot_shifted`), `model::libm` (expf, sincosf, and the portable build's calls to
`fma`) and the rest. World-steps are counted as the runs of `finish`'s `s.has_prev = 1` in
step.rs (once a step; the instructions' counts are their runs).

    CUMULEARN_ISA=avx2 valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file=cg.out \\
        target/release/cumulearn bench --backend cpu --worlds 4 --steps 40000 --repeats 1 --threads 1
    python3 scripts/callgrind-stages.py cg.out target/release/cumulearn [step.rs [function]]

The marks are read from src/model/step.rs, or from the given copy: the one the binary was
built from (`git show COMMIT:src/model/step.rs`), since the line tables name its lines.

The release profile keeps line tables (`debug = 1` in Cargo.toml), so the product's own
binary is the one measured. Prints a Markdown table, instructions per world-step.
"""
import collections
import os
import re
import subprocess
import sys

STAGES = ["sense", "codes", "eval", "learn", "reinforce", "act", "draws", "test", "bookkeeping"]
PARTS = ["rows", "overlap dots", "libm", "other"]


def counts(path, function):
    """Instructions at each address of `function` (calls' inclusive costs at their call
    sites), and the callee at each call site."""
    names = {}
    cost, callee = collections.Counter(), {}
    fn = cfn = None
    addr = line = 0
    call = False

    def name(text):
        m = re.match(r"\((\d+)\)(?: (.*))?", text)
        if not m:
            return text
        if m.group(2) is not None:
            names[m.group(1)] = m.group(2)
        return names.get(m.group(1), "?")

    def num(t):
        return int(t, 16) if t.startswith("0x") else int(t)

    def pos(t, cur):
        if t == "*":
            return cur
        if t[0] in "+-":
            return cur + (1 if t[0] == "+" else -1) * num(t[1:])
        return num(t)

    for raw in open(path):
        s = raw.rstrip("\n")
        if not s:
            continue
        if s.startswith("fn="):
            fn = name(s[3:])
        elif s.startswith("cfn="):
            cfn = name(s[4:])
        elif s.startswith("calls="):
            call = True
        elif s[0] in "+-*0123456789":
            t = s.split()
            addr, line = pos(t[0], addr), pos(t[1], line)
            if fn == function:
                cost[addr] += int(t[2]) if len(t) > 2 else 0
                if call:
                    callee[addr] = cfn
            call = False
    return cost, callee


def inline_chains(binary, addrs):
    """Each address's inline chain, innermost first: (function, file:line)."""
    out = subprocess.run(
        ["addr2line", "-a", "-i", "-f", "-C", "-e", binary] + [hex(a) for a in addrs],
        capture_output=True, text=True, check=True,
    ).stdout.splitlines()
    chains, cur, i = {}, None, 0
    while i < len(out):
        if out[i].startswith("0x"):
            cur = int(out[i], 16)
            chains[cur] = []
            i += 1
        else:
            chains[cur].append((out[i], out[i + 1]))
            i += 2
    return chains


def marks(step_rs):
    """Each line of step.rs inside a `stage!(name, ..)` (but `step`, the whole step): the
    names of the marks around it, outermost first."""
    text = open(step_rs).read().splitlines()
    inside = {}
    for n, t in enumerate(text, 1):
        if t.lstrip().startswith("//"):
            continue
        for m in re.finditer(r"stage!\((\w+),", t):
            if m.group(1) == "step":
                continue
            depth, end = 0, None
            for k, s in enumerate([t[m.start() + 6:]] + text[n:]):
                for ch in s:
                    depth += ch == "("
                    depth -= ch == ")"
                    if depth == 0:
                        end = n + k
                        break
                if end is not None:
                    break
            for x in range(n, end + 1):
                inside.setdefault(x, []).append(m.group(1))
    return inside


def world_steps(cost, chains, step_rs):
    """The runs of `finish`'s `s.has_prev = 1` (the first in step.rs), once a step: the most
    runs of an instruction inlined from that line."""
    code = open(step_rs).read().split("#[cfg(test)]")[0].splitlines()
    line = next(n for n, t in enumerate(code, 1) if t.strip() == "s.has_prev = 1;")
    at = [c for a, c in cost.items() if chains.get(a) and re.search(rf"src/model/step\.rs:{line}\b", chains[a][0][1])]
    return max(at, default=0)


def main():
    path, binary = sys.argv[1], sys.argv[2]
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    step_rs = sys.argv[3] if len(sys.argv) > 3 else os.path.join(root, "src/model/step.rs")
    function = sys.argv[4] if len(sys.argv) > 4 else "cumulearn::model::simd::x86::run_block_avx2"
    cost, callee = counts(path, function)
    if not cost:
        sys.exit(f"{path}: no instructions of {function} (was it run with --dump-instr=yes?)")
    chains = inline_chains(binary, sorted(cost))
    inside = marks(step_rs)
    steps = world_steps(cost, chains, step_rs)
    if not steps:
        sys.exit(f"{path}: no runs of step.rs's `s.has_prev = 1` in {function}")
    table = collections.defaultdict(collections.Counter)
    for a, c in cost.items():
        chain = chains.get(a, [])
        stage = sub = None
        for f, loc in reversed(chain):
            m = re.match(r"(.*):(\d+)", loc)
            if m and m.group(1).endswith("src/model/step.rs") and int(m.group(2)) in inside:
                names = inside[int(m.group(2))]
                stage = stage or names[0]
                sub = next((s for s in names if s != stage), sub)
        stage = "draws" if sub == "draws" else stage or "bookkeeping"
        part = "other"
        for f, _ in chain:
            if re.search(r"add_rows|scatter_rows|load_cut|store_cut|axpy|Kernel>::(load|store)\b", f):
                part = "rows"
            elif "dot_shifted" in f:
                part = "overlap dots"
            elif "libm::" in f or re.search(r"Kernel>?::(sigmoid|sin_cos)", f):
                part = "libm"
            else:
                continue
            break
        if a in callee:
            cs = (callee[a] or "").split("::")[-1]
            stage = {"signal": "reinforce", "track_errors": "reinforce", "apply": "act"}.get(cs, stage)
            part = "libm" if cs in ("fma", "fmaf") else "other"
        table[stage][part] += c
    total = sum(cost.values())
    print(f"{function}: {total:,} instructions, {steps:,} world-steps\n")
    print("| stage | per world-step | share | " + " | ".join(PARTS) + " |")
    print("|---|---:|---:|" + "---:|" * len(PARTS))
    for s in STAGES:
        n = sum(table[s].values())
        cells = " | ".join(f"{table[s][p] / steps:,.1f}" if table[s][p] else "" for p in PARTS)
        print(f"| {s} | {n / steps:,.1f} | {100 * n / total:.1f}% | {cells} |")
    parts = " | ".join(f"{sum(table[s][p] for s in STAGES) / steps:,.1f}" for p in PARTS)
    print(f"| step | {total / steps:,.1f} | 100% | {parts} |")


if __name__ == "__main__":
    main()
