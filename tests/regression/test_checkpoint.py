#!/usr/bin/python3
"""Checkpoint/resume tests of `mcafrac run` (issue 6, docs/robustness.md).

Cases:
  kill     SIGKILL a run at seeded random points of its progress (load.csv rows, after its first
           checkpoint; 5 kill points, two of which kill the resumed run once more), resume each with `run --resume DIR`, and
           compare every output with an uninterrupted run bit for bit: load.csv,
           broken_pairs.csv, profile.csv, elements.pvd, pairs.pvd, every vtu/*.vtu (the final
           frames hold the final state: positions, velocities, rotations, stresses, bond states,
           face stresses) and summary.json without its wall-clock fields.
  sigterm  SIGTERM and SIGINT: exit code 143 / 130, summary.json status "interrupted", a
           checkpoint; then resume: identical to the uninterrupted run.
  bad      the malformed-checkpoint catalogue, generated from a real checkpoint with a fixed
           seed: truncations at random bytes, bit flips, wrong magic, other format version, other
           byte order, trailing bytes, another configuration, missing checkpoint, missing run
           directory, unwritable run directory, missing config.resolved.toml, a damaged load.csv,
           extra arguments. Each must exit 2 with one line on stderr that names the file and what
           is wrong. Also: a damaged checkpoint.bin next to a good checkpoint.prev.bin resumes.

Usage: test_checkpoint.py MCAFRAC SOURCE_DIR WORK_DIR CASE
"""
import json
import os
import random
import shutil
import signal
import struct
import subprocess
import sys
import time

MCAFRAC, SRC, WORK, CASE = sys.argv[1:5]
CONFIG = os.path.join(SRC, "tests/regression/golden/small_punch.toml")
# Small punch pull-off that breaks bonds, with every output on: VTU frames with pairs, a stress
# profile, and checkpoints every 1000 of its 15319 steps.
SETS = ["output.snapshots=5", "output.pairs=true", "output.load_rows=400",
        "output.profile_stress=1e8", "run.checkpoint_every=1000"]
# summary.json fields that measure wall-clock time (not part of the bit-identity).
WALL_FIELDS = ("wall_seconds", "element_steps_per_second", "phase_seconds")
failures = []


def fail(msg):
    failures.append(msg)
    print(f"FAIL [{CASE}]: {msg}", file=sys.stderr)


def run_args(out, extra=()):
    args = [MCAFRAC, "run", CONFIG, "-q", "-o", out]
    for s in list(SETS) + list(extra):
        args += ["--set", s]
    return args


def start(args):
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def run(args):
    return subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def resume(out):
    return run([MCAFRAC, "run", "--resume", out, "-q"])


def outputs(out):
    """Every output file of a run directory: relative path -> bytes (summary without wall)."""
    files = {}
    for root, _, names in os.walk(out):
        for n in names:
            p = os.path.join(root, n)
            rel = os.path.relpath(p, out)
            if rel.startswith("checkpoint") or rel.endswith(".tmp"):
                continue
            with open(p, "rb") as f:
                data = f.read()
            if rel == "config.resolved.toml":  # the checkpoint keys may differ between runs
                data = b"".join(l for l in data.splitlines(True)
                                if not l.startswith(b"checkpoint_"))
            if rel == "summary.json":
                j = json.loads(data)
                for k in WALL_FIELDS:
                    j.pop(k, None)
                data = json.dumps(j, indent=2).encode()
            files[rel] = data
    return files


def compare(ref, out, label):
    a, b = outputs(ref), outputs(out)
    if sorted(a) != sorted(b):
        fail(f"{label}: files differ: {sorted(set(a) ^ set(b))}")
        return False
    bad = [k for k in a if a[k] != b[k]]
    if bad:
        fail(f"{label}: not bit-identical: {bad}")
        return False
    return True


def reference():
    ref = os.path.join(WORK, "reference")
    t0 = time.monotonic()
    r = run(run_args(ref))
    if r.returncode != 0:
        fail(f"reference run exited {r.returncode}: {r.stderr}")
        sys.exit(1)
    return ref, time.monotonic() - t0


def rows_of(out):
    """Rows in load.csv so far (header excluded)."""
    try:
        with open(os.path.join(out, "load.csv"), "rb") as f:
            return max(0, f.read().count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def kill_at(proc, out, rows):
    """SIGKILLs `proc` once load.csv has `rows` rows and a checkpoint exists. The kill points
    are progress points, not delays, so that a faster or slower machine kills at the same place
    of the run. True if killed (False: the run ended first)."""
    ck = os.path.join(out, "checkpoint.bin")
    while proc.poll() is None:
        if rows_of(out) >= rows and os.path.exists(ck):
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            return True
        time.sleep(0.002)
    return False


def steps_of(out):
    with open(os.path.join(out, "load.csv")) as f:
        rows = f.read().splitlines()
    return rows[-1].split(",")[0] if len(rows) > 1 else "0"


def case_kill():
    ref, _ = reference()
    total = rows_of(ref)
    rng = random.Random(20261216)
    identical = 0
    for k in range(5):
        out = os.path.join(WORK, f"kill{k}")
        shutil.rmtree(out, ignore_errors=True)
        # A seeded kill point between 5 % and 85 % of the run's load rows.
        first = rng.randint(total // 20, total * 85 // 100)
        if not kill_at(start(run_args(out)), out, first):
            fail(f"kill point {k}: the run ended before it could be killed")
            continue
        at = steps_of(out)
        again = ""
        if k % 2 == 1:  # kill the resumed run too, further on
            second = rng.randint(first + (total - first) // 4, total * 95 // 100)
            if not kill_at(start([MCAFRAC, "run", "--resume", out, "-q"]), out, second):
                fail(f"kill point {k}: the resumed run ended before it could be killed")
                continue
            again = f", killed again at load row step {steps_of(out)}"
        r = resume(out)
        if r.returncode != 0:
            fail(f"kill point {k}: resume exited {r.returncode}: {r.stderr}")
            continue
        same = compare(ref, out, f"kill point {k}")
        identical += same
        print(f"kill point {k}: killed after load row step {at}{again}; resumed; "
              f"{'identical' if same else 'DIFFERENT'}")
    print(f"fault injection: 5 SIGKILL points (7 kills), {identical} bit-identical")


def case_sigterm():
    ref, _ = reference()
    for sig, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        out = os.path.join(WORK, f"sig{int(sig)}")
        shutil.rmtree(out, ignore_errors=True)
        # No periodic checkpoint: the one the signal writes is the only one.
        proc = start(run_args(out, ["run.checkpoint_every=0"]))
        load = os.path.join(out, "load.csv")
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < 60:
            if os.path.exists(load) and os.path.getsize(load) > 8000:
                break
            time.sleep(0.005)
        proc.send_signal(sig)
        _, err = proc.communicate()
        if proc.returncode != code:
            fail(f"{sig.name}: exit code {proc.returncode}, expected {code}: {err}")
            continue
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
        if summary.get("status") != "interrupted" or summary.get("signal") != sig.name:
            fail(f"{sig.name}: summary status {summary.get('status')}, signal "
                 f"{summary.get('signal')}")
        if not os.path.exists(os.path.join(out, "checkpoint.bin")):
            fail(f"{sig.name}: no checkpoint written")
        if "--resume" not in err:
            fail(f"{sig.name}: the message does not say how to resume: {err}")
        r = resume(out)
        if r.returncode != 0:
            fail(f"{sig.name}: resume exited {r.returncode}: {r.stderr}")
            continue
        if compare(ref, out, sig.name):
            print(f"{sig.name}: exit {code}, interrupted at step {summary.get('steps')}, "
                  "resumed: identical")
        if os.path.exists(os.path.join(out, "checkpoint.bin")):
            fail(f"{sig.name}: the completed run kept its checkpoint")


# --- malformed checkpoints ------------------------------------------------------------------

def fnv1a(data):
    h = 0xcbf29ce484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def reseal_header(b):
    b = bytearray(b)
    b[56:64] = struct.pack("<Q", fnv1a(bytes(b[:56])))
    return bytes(b)


def good_checkpoint():
    """A run directory stopped by SIGTERM: its checkpoint and outputs."""
    base = os.path.join(WORK, "base")
    shutil.rmtree(base, ignore_errors=True)
    proc = start(run_args(base, ["run.checkpoint_every=0"]))
    load = os.path.join(base, "load.csv")
    while proc.poll() is None and not (os.path.exists(load) and os.path.getsize(load) > 4000):
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    proc.communicate()
    if proc.returncode != 143:
        fail(f"could not make a checkpoint (exit {proc.returncode})")
        sys.exit(1)
    with open(os.path.join(base, "checkpoint.bin"), "rb") as f:
        return base, f.read()


def case_bad():
    base, good = good_checkpoint()
    rng = random.Random(6)
    n = len(good)
    cases = []  # (name, checkpoint bytes or None, setup function or None, substrings, code)
    cuts = sorted({0, 4, 8, 40, 63, 64, 70, n - 1} | {rng.randrange(1, n) for _ in range(20)})
    for cut in cuts:
        want = "empty file" if cut == 0 else "truncated"
        cases.append((f"truncated at byte {cut} of {n}", good[:cut], None, [want], 2))
    for _ in range(14):
        pos = rng.randrange(n)
        bit = rng.randrange(8)
        b = bytearray(good)
        b[pos] ^= 1 << bit
        want = ("wrong magic" if pos < 8 else "header corrupted" if pos < 64
                else "payload corrupted")
        cases.append((f"bit {bit} of byte {pos} flipped", bytes(b), None, [want], 2))
    cases.append(("wrong magic", b"NOTACKPT" + good[8:], None, ["wrong magic"], 2))
    cases.append(("not a checkpoint at all", b"version = 1\n" * 10, None, ["wrong magic"], 2))
    v2 = reseal_header(good[:8] + struct.pack("<I", 2) + good[12:])
    cases.append(("format version 2", v2, None, ["format version 2", "reads version 1"], 2))
    swapped = reseal_header(good[:12] + struct.pack("<I", 0x04030201) + good[16:])
    cases.append(("other byte order", swapped, None, ["other byte order"], 2))
    cases.append(("trailing bytes", good + b"\0" * 17, None, ["17 unexpected bytes"], 2))

    def other_config(d):
        p = os.path.join(d, "config.resolved.toml")
        with open(p) as f:
            text = f.read()
        with open(p, "w") as f:
            f.write(text.replace("threshold = ", "threshold = 1", 1))
    cases.append(("checkpoint of another config", good, other_config,
                  ["another configuration", "config.resolved.toml"], 2))

    def removes(name):
        return lambda d: os.remove(os.path.join(d, name))
    cases.append(("missing checkpoint", None, removes("checkpoint.bin"),
                  ["no checkpoint (file missing)"], 2))
    cases.append(("missing config.resolved.toml", good, removes("config.resolved.toml"),
                  ["config.resolved.toml", "missing"], 2))

    def short_load(d):
        p = os.path.join(d, "load.csv")
        os.truncate(p, os.path.getsize(p) // 2)
    cases.append(("load.csv shorter than recorded", good, short_load,
                  ["load.csv", "fewer than"], 2))

    cases.append(("broken_pairs.csv missing", good, removes("broken_pairs.csv"),
                  ["broken_pairs.csv"], 2))

    def bad_rows(d):
        p = os.path.join(d, "load.csv")
        with open(p, "r+b") as f:
            data = f.read()
            f.seek(0)
            f.write(data.replace(b"\n", b";", 3))
    cases.append(("load.csv rows changed", good, bad_rows, ["load.csv", "rows"], 2))

    results = []

    def check(name, args, subs, code, file_named):
        r = run(args)
        lines = [l for l in r.stderr.splitlines() if l.strip()]
        ok = (r.returncode == code and len(lines) == 1 and lines[0].startswith("mcafrac: error:")
              and file_named in lines[0] and all(s in lines[0] for s in subs))
        if not ok:
            fail(f"{name}: exit {r.returncode} (expected {code}), stderr: {r.stderr!r}, "
                 f"expected one line naming {file_named} with {subs}")
        results.append((name, r.returncode, lines[0] if lines else ""))

    for k, (name, data, setup, subs, code) in enumerate(cases):
        d = os.path.join(WORK, f"bad{k:02d}")
        shutil.rmtree(d, ignore_errors=True)
        shutil.copytree(base, d)
        os.remove(os.path.join(d, "checkpoint.prev.bin")) if os.path.exists(
            os.path.join(d, "checkpoint.prev.bin")) else None
        if data is not None:
            with open(os.path.join(d, "checkpoint.bin"), "wb") as f:
                f.write(data)
        if setup:
            setup(d)
        named = "load.csv" if "load.csv" in name else (
            "broken_pairs.csv" if "broken_pairs" in name else
            "config.resolved.toml" if "resolved" in name else "checkpoint.bin")
        check(name, [MCAFRAC, "run", "--resume", d, "-q"], subs, code, os.path.join(d, named)
              if named != "checkpoint.bin" else os.path.join(d, "checkpoint.bin"))

    missing = os.path.join(WORK, "no_such_run")
    check("missing run directory", [MCAFRAC, "run", "--resume", missing], ["not a run directory"],
          2, missing)
    # Unwritable run directory: a read-only directory (root ignores modes: use /proc/self).
    ro = os.path.join(WORK, "read_only")
    shutil.rmtree(ro, ignore_errors=True)
    shutil.copytree(base, ro)
    os.chmod(ro, 0o555)
    target = ro if os.geteuid() != 0 else "/proc/self"
    check("unwritable run directory", [MCAFRAC, "run", "--resume", target], ["not writable"], 2,
          target)
    os.chmod(ro, 0o755)
    check("--resume with a config file", [MCAFRAC, "run", CONFIG, "--resume", base],
          ["--resume", "do not also give"], 2, "--resume")

    # A damaged last checkpoint next to a good previous one: resumed from the previous one.
    d = os.path.join(WORK, "fallback")
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(base, d)
    shutil.copy(os.path.join(d, "checkpoint.bin"), os.path.join(d, "checkpoint.prev.bin"))
    with open(os.path.join(d, "checkpoint.bin"), "wb") as f:
        f.write(good[: n // 2])
    r = resume(d)
    if r.returncode != 0 or "using" not in r.stderr or "checkpoint.prev.bin" not in r.stderr:
        fail(f"fallback to checkpoint.prev.bin: exit {r.returncode}: {r.stderr}")
    results.append(("damaged checkpoint.bin, good checkpoint.prev.bin", r.returncode,
                    "resumed from checkpoint.prev.bin"))

    for name, code, line in results:
        print(f"{code}  {name}: {line}")
    print(f"malformed checkpoint catalogue: {len(results)} inputs, "
          f"{len(results) - len(failures)} as expected")


os.makedirs(WORK, exist_ok=True)
{"kill": case_kill, "sigterm": case_sigterm, "bad": case_bad}[CASE]()
if failures:
    print(f"{CASE}: {len(failures)} failed", file=sys.stderr)
    sys.exit(1)
print(f"{CASE}: passed")
