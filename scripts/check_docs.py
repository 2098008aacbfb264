#!/usr/bin/env python3
"""Check that the documentation cannot rot: run its examples and resolve its links.

    python3 scripts/check_docs.py [--hexapodd PATH] [FILE.md ...]

Without files it checks README.md, CHANGELOG.md and docs/*.md. Fenced code blocks, by their
info string:

  ```sh            run, as one bash script (`set -euo pipefail`), in a scratch directory that
                   links to the repository's top-level files; `hexapodd` is the binary given by
                   --hexapodd (default target/debug/hexapodd) and `python3` the one on PATH.
  ```sh check      not run (it needs a serial port, a gamepad or a long run), but every
                   `hexapodd …` and `cargo run … -- …` command in it is parsed by hexapodd itself
                   (the command with `--help` appended must be accepted), every `cargo bench
                   --bench NAME` names a bench, and every relative path in it exists.
  ```text output   what the ```sh block before it prints: each of its lines not holding "..."
                   or "…" is a line of that block's stdout (surrounding blanks trimmed).
  ```python        compiled; ```python run is also run, in the same scratch directory.
  ```toml, ```json parsed.
  ```text          not checked (key maps, illustrations).

docs/foxglove-layout.json must be JSON naming only topics of the guide's table. Every
relative link and image, [text](path) or [text](path#anchor), must name an existing file,
and an anchor a heading of that file (GitHub's slugs). Exits 1 with one line per failure.
"""

import argparse
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FENCE = re.compile(r"^(\s*)```(.*)$")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def blocks(text):
    """(line number, info string, body) of each fenced block."""
    out, info, body, start, indent = [], None, [], 0, ""
    for n, line in enumerate(text.splitlines(), 1):
        m = FENCE.match(line)
        if m and info is None:
            indent, info, body, start = m.group(1), m.group(2).strip(), [], n
        elif m and info is not None:
            out.append((start, info, "\n".join(body) + "\n"))
            info = None
        elif info is not None:
            # A block indented in a list item: its lines carry the fence's indentation.
            body.append(line[len(indent) :] if line.startswith(indent) else line)
    return out


def slug(heading):
    """GitHub's anchor for a heading."""
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(path):
    text = path.read_text(encoding="utf-8")
    # Headings outside code blocks only.
    text = re.sub(r"^\s*```.*?^\s*```", "", text, flags=re.S | re.M)
    return {slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", text, re.M)}


def check_links(path, text, fail):
    # Links inside code blocks are code, not links.
    prose = re.sub(r"^\s*```.*?^\s*```", "", text, flags=re.S | re.M)
    prose = re.sub(r"`[^`\n]*`", "", prose)
    for m in LINK.finditer(prose):
        target = m.group(1)
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):
            continue  # http:, https:, mailto:
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        if not dest.exists():
            fail(f"{path.relative_to(ROOT)}: link to {target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            fail(f"{path.relative_to(ROOT)}: link to {target}: no such heading")


def scratch_dir():
    """A directory linking to the repository's top-level entries, so examples read the
    config files and write their outputs elsewhere."""
    d = Path(tempfile.mkdtemp(prefix="hexapod-docs-"))
    for entry in ROOT.iterdir():
        if entry.name not in (".git", "target"):
            (d / entry.name).symlink_to(entry)
    return d


def commands(script):
    """The script's commands, continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n", " ", script)
    for line in joined.splitlines():
        try:
            words = shlex.split(line, comments=True)
        except ValueError:
            words = line.split()
        # `a && b`, `a; b`, `(cd x && b)`: each part is a command.
        part = []
        for w in words + [";"]:
            if w in ("&&", "||", ";", "|"):
                if part:
                    yield part
                part = []
            else:
                part.append(w.strip("()"))


def parse_check(words, hexapodd, cwd, fail, where):
    """A command that is not run: hexapodd parses it, or its paths exist."""
    if words[0] == "sudo":
        words = words[1:]
    args = None
    if words[0] == "hexapodd":
        args = words[1:]
    elif words[:2] == ["cargo", "run"]:
        if "--" in words:
            args = words[words.index("--") + 1 :]
        else:
            args = []
        features = [words[i + 1] for i, w in enumerate(words[:-1]) if w == "--features"]
        cargo = tomllib.loads((ROOT / "Cargo.toml").read_text())
        for f in features:
            if f not in cargo.get("features", {}):
                fail(f"{where}: `{' '.join(words)}`: no feature {f}")
    elif words[:2] == ["cargo", "bench"]:
        for i, w in enumerate(words[:-1]):
            if w == "--bench" and not (ROOT / "benches" / f"{words[i + 1]}.rs").exists():
                fail(f"{where}: `{' '.join(words)}`: no bench {words[i + 1]}")
        return
    if args is not None:
        r = subprocess.run(
            [hexapodd, *args, "--help"], cwd=cwd, capture_output=True, text=True
        )
        if r.returncode != 0:
            err = (r.stderr.strip().splitlines() or ["?"])[0]
            fail(f"{where}: `{' '.join(words)}` does not parse: {err}")
        return
    for w in words[1:]:
        if "/" in w and not w.startswith(("-", "/", "http")) and "*" not in w:
            p = w.split("[")[0].rstrip("/")
            if p and not (cwd / p).exists() and not (ROOT / p).exists():
                fail(f"{where}: `{' '.join(words)}`: no such path {p}")


def check_layout(fail):
    """docs/foxglove-layout.json is JSON, and every topic it shows is one the guide lists."""
    path = ROOT / "docs/foxglove-layout.json"
    try:
        layout = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        fail(f"docs/foxglove-layout.json: {e}")
        return
    guide = (ROOT / "docs/guide.md").read_text(encoding="utf-8")
    topics = set()

    def walk(v):
        if isinstance(v, dict):
            for k, x in v.items():
                if k == "publish":  # the 3D panel's click-to-publish defaults
                    continue
                if k.startswith("/"):
                    topics.add(k)
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, str) and re.match(r"^/[a-z]", v):
            topics.add(v.split(".")[0])

    walk(layout["configById"])
    for t in sorted(topics):
        if f"`{t}`" not in guide:
            fail(f"docs/foxglove-layout.json: topic {t} is not in docs/guide.md's topic table")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hexapodd", default=str(ROOT / "target/debug/hexapodd"))
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    hexapodd = str(Path(a.hexapodd).resolve())
    files = [Path(f).resolve() for f in a.files] or [
        ROOT / "README.md",
        ROOT / "CHANGELOG.md",
        *sorted((ROOT / "docs").glob("*.md")),
    ]
    failures = []
    fail = failures.append
    cwd = scratch_dir()
    bindir = cwd / ".bin"
    bindir.mkdir()
    (bindir / "hexapodd").symlink_to(hexapodd)
    env = dict(os.environ, PATH=f"{bindir}{os.pathsep}{os.environ['PATH']}")
    ran = 0
    t0 = time.monotonic()
    for path in files:
        text = path.read_text(encoding="utf-8")
        check_links(path, text, fail)
        last_stdout = None
        for line, info, body in blocks(text):
            where = f"{path.relative_to(ROOT)}:{line}"
            words = info.split()
            lang, marks = (words[0] if words else ""), set(words[1:])
            if lang == "sh" and "check" in marks:
                for cmd in commands(body):
                    parse_check(cmd, hexapodd, cwd, fail, where)
            elif lang == "sh":
                r = subprocess.run(
                    ["bash", "-c", "set -euo pipefail\n" + body],
                    cwd=cwd,
                    env=env,
                    capture_output=True,
                    text=True,
                )
                ran += 1
                last_stdout = r.stdout
                if r.returncode != 0:
                    tail = " | ".join(r.stderr.strip().splitlines()[-3:])
                    fail(f"{where}: the example exits with {r.returncode}: {tail}")
            elif lang == "text" and "output" in marks:
                if last_stdout is None:
                    fail(f"{where}: an output block with no ```sh block before it")
                    continue
                printed = {l.strip() for l in last_stdout.splitlines()}
                for l in body.splitlines():
                    if l.strip() and "..." not in l and "…" not in l and l.strip() not in printed:
                        fail(f"{where}: the example does not print {l.strip()!r}")
            elif lang == "python":
                try:
                    compile(body, where, "exec")
                except SyntaxError as e:
                    fail(f"{where}: {e}")
                    continue
                if "run" in marks:
                    r = subprocess.run(
                        ["python3", "-c", body], cwd=cwd, env=env, capture_output=True, text=True
                    )
                    ran += 1
                    last_stdout = r.stdout
                    if r.returncode != 0:
                        tail = " | ".join(r.stderr.strip().splitlines()[-3:])
                        fail(f"{where}: the example exits with {r.returncode}: {tail}")
            elif lang == "toml":
                try:
                    tomllib.loads(body)
                except tomllib.TOMLDecodeError as e:
                    fail(f"{where}: {e}")
            elif lang == "json":
                try:
                    json.loads(body)
                except json.JSONDecodeError as e:
                    fail(f"{where}: {e}")
    check_layout(fail)
    # rmtree removes the links, never what they point to.
    shutil.rmtree(cwd)
    for f in failures:
        print(f, file=sys.stderr)
    print(
        f"docs: {len(files)} files, {ran} examples run in {time.monotonic() - t0:.1f} s, "
        f"{len(failures)} failures"
    )
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
