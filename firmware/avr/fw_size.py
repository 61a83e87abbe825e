#!/usr/bin/env python3
"""Flash, static SRAM and worst-case stack of the firmware ELF, against budgets.

Stack method: gcc's -fstack-usage (.su) gives each compiled function's own
frame (pushed registers plus locals; on the AVR the figure also counts the
2-byte return address, which is taken off here and added per call edge). The call graph comes from the linked
ELF's disassembly (call/rcall, and jmp/rjmp to another function's entry as a
tail call). The disassembly also gives a second figure per function, its
pushes plus the frame its prologue reserves (`rcall .+0`, `sbiw`/`subi` on Y
between `in r28, SPL` and `out SPL, r28`); a function is charged the larger
of the two, which covers libgcc and avr-libc code (no .su) and stale .su
files. A call adds its 2-byte return address. The worst
case is the deepest path from main, plus the deepest interrupt handler (its
entry pushes a 2-byte PC): handlers do not nest, since none re-enables
interrupts. Recursion or an indirect call (icall/ijmp) makes the figure
unbounded, and this script then fails rather than print a guess.

Registers r2-r5 belong to the hand-written UART interrupt handlers
(firmware/avr/isr_asm.h: the image is compiled with -ffixed-r2 ... -ffixed-r5):
the script also fails if any code but an interrupt handler names one of them,
library code linked in included.
"""
import argparse
import collections
import pathlib
import re
import subprocess
import sys

FUNC_RE = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
INSN_RE = re.compile(r"^\s*([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(\S+)\s*(.*)$")
TARGET_RE = re.compile(r";\s*0x([0-9a-f]+) <([^>+]+)(\+0x[0-9a-f]+)?>")
FIXED_RE = re.compile(r"\br[2-5]\b")
CALLS = {"call", "rcall"}
JUMPS = {"jmp", "rjmp"}


def sections(size_tool: str, elf: str) -> dict[str, int]:
    out = subprocess.run([size_tool, "-A", elf], check=True, capture_output=True, text=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


def frames_from_su(su_dir: pathlib.Path) -> dict[str, int]:
    frames: dict[str, int] = {}
    for su in su_dir.rglob("*.su"):
        for line in su.read_text().splitlines():
            where, size, kind = line.split("\t")
            if kind != "static":
                sys.exit(f"stack: {where} has {kind} stack usage; no bound")
            name = where.rsplit(":", 1)[1]
            frames[name] = max(frames.get(name, 0), int(size))  # same static name in two files: take the larger
    return frames


def call_graph(objdump: str, elf: str):
    """Per function: callees with the bytes the call itself pushes, own stack bytes seen, indirect
    calls; and the functions that name r2-r5."""
    out = subprocess.run([objdump, "-d", elf], check=True, capture_output=True, text=True).stdout
    edges = collections.defaultdict(set)
    pushes = collections.Counter()
    indirect = set()
    fixed = set()
    func = None
    prologue = False  # between `in r28, 0x3d` (SPL) and `out 0x3d, r28`
    for line in out.splitlines():
        m = FUNC_RE.match(line)
        if m:
            if not m.group(2).startswith("."):  # .do_clear_bss_loop and such are local labels
                func = m.group(2)
                edges[func]
                prologue = False
            continue
        m = INSN_RE.match(line)
        if not m or func is None:
            continue
        op, args = m.group(2), m.group(3)
        if FIXED_RE.search(args.split(";")[0]):
            fixed.add(func)
        if op == "push":
            pushes[func] += 1
        elif op == "in" and args.startswith("r28, 0x3d"):
            prologue = True
        elif op == "out" and args.startswith("0x3d, r28"):
            prologue = False
        elif prologue and op in ("sbiw", "subi") and args.startswith("r28, "):
            pushes[func] += int(args.split(",")[1].split()[0], 0)
        elif prologue and op == "sbci" and args.startswith("r29, "):
            pushes[func] += 256 * int(args.split(",")[1].split()[0], 0)
        elif op in ("icall", "ijmp", "eicall", "eijmp"):
            indirect.add(func)
        elif op in CALLS or op in JUMPS:
            t = TARGET_RE.search(args)
            if not t:
                continue
            target, inside = t.group(2), t.group(3)
            if inside or target == func:
                if op == "rcall" and inside:
                    pushes[func] += 2  # `rcall .+0` reserves two stack bytes
                continue
            edges[func].add((target, 2 if op in CALLS else 0))
    return edges, pushes, indirect, fixed


def worst_stack(root, edges, own, indirect):
    memo, active = {}, set()

    def depth(f):
        if f in indirect:
            sys.exit(f"stack: {f} makes an indirect call; no bound")
        if f in active:
            sys.exit(f"stack: recursion through {f}; no bound")
        if f not in memo:
            active.add(f)
            memo[f] = own(f) + max((ret + depth(g) for g, ret in edges.get(f, ())), default=0)
            active.discard(f)
        return memo[f]

    return depth(root)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elf", required=True)
    ap.add_argument("--su-dir", required=True, type=pathlib.Path)
    ap.add_argument("--objdump", default="avr-objdump")
    ap.add_argument("--size", default="avr-size")
    ap.add_argument("--flash-max", type=int, required=True)
    ap.add_argument("--sram-max", type=int, required=True)
    ap.add_argument("--sram-total", type=int, required=True)
    a = ap.parse_args()

    s = sections(a.size, a.elf)
    flash = s.get(".text", 0) + s.get(".data", 0)
    sram = s.get(".data", 0) + s.get(".bss", 0) + s.get(".noinit", 0)

    frames = frames_from_su(a.su_dir)
    edges, pushes, indirect, fixed = call_graph(a.objdump, a.elf)

    def own(f):
        return max(frames.get(f, 2) - 2, pushes[f])

    isrs = sorted(f for f in edges if re.fullmatch(r"__vector_\d+", f))
    main_stack = 2 + worst_stack("main", edges, own, indirect)  # return address of the call from __init
    isr_stacks = {f: 2 + worst_stack(f, edges, own, indirect) for f in isrs}
    worst_isr = max(isr_stacks, key=isr_stacks.get) if isr_stacks else None
    stack = main_stack + (isr_stacks[worst_isr] if worst_isr else 0)

    print(f"flash        {flash:6d} B of {a.flash_max} budget  (.text {s.get('.text', 0)} + .data {s.get('.data', 0)})")
    print(f"static SRAM  {sram:6d} B of {a.sram_max} budget  (.data + .bss + .noinit)")
    print(f"stack        {stack:6d} B worst case  (main {main_stack} + ISR {worst_isr} {isr_stacks.get(worst_isr, 0)}; .su + call graph)")
    print(f"SRAM free    {a.sram_total - sram - stack:6d} B of {a.sram_total} after static SRAM and worst-case stack")
    strays = sorted(f for f in fixed if f not in isrs)
    print(f"r2-r5        only in {', '.join(sorted(fixed)) or 'nothing'}" if not strays else
          f"r2-r5        ALSO USED BY {', '.join(strays)}: the UART handlers' registers (isr_asm.h)")
    ok = flash <= a.flash_max and sram <= a.sram_max and sram + stack <= a.sram_total
    if not ok:
        print("size: OVER BUDGET", file=sys.stderr)
    return 0 if ok and not strays else 1


if __name__ == "__main__":
    sys.exit(main())
