"""The README's snippets run as written, after the commands they follow.

Each Python snippet is executed in a fresh folder after the README's own
``$ radarcli ...`` lines that make the files it opens (found by their ``-o``),
and the "look at the results" commands are run and their shown output compared.
"""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

from radarcli.cli import main

README = Path(__file__).resolve().parents[1] / "README.md"
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def _blocks() -> list[tuple[str, str]]:
    return [(m.group(1), m.group(2)) for m in _FENCE.finditer(README.read_text())]


def _commands() -> list[tuple[str, list[str]]]:
    """Every ``$ radarcli`` line of the console blocks with the output lines shown after it,
    and every line of the ``sh`` blocks (the reproduction commands)."""
    out: list[tuple[str, list[str]]] = []
    for lang, body in _blocks():
        if lang == "sh":
            out += [(line, []) for line in body.splitlines() if line.strip()]
            continue
        if lang != "console":
            continue
        for line in body.splitlines():
            if line.startswith("$ "):
                out.append((line[2:], []))
            elif out:
                out[-1][1].append(line)
    return [(c, shown) for c, shown in out if c.startswith(("radarcli ", "printf "))]


def _words(command: str) -> list[str]:
    return shlex.split(command, comments=True)


def _maker(name: str) -> str:
    """The first README command that writes ``name`` (``-o name``)."""
    for command, _ in _commands():
        words = _words(command)
        for flag in ("-o", ">"):
            if flag in words and words[words.index(flag) + 1] == name:
                return command
    raise AssertionError(f"no README command writes {name}")


def _run(command: str, folder: Path, done: set[str]) -> tuple[str, str]:
    """Run one README command line (its inputs made first); return (stdout, stderr)."""
    words = _words(command)
    if words[0] == "printf":  # a pipeline TOML of the reproduction commands
        subprocess.run(command, shell=True, cwd=folder, check=True)
        return "", ""
    redirect = None
    head = None
    if ">" in words:
        redirect = words[words.index(">") + 1]
        words = words[: words.index(">")]
    if "|" in words:
        pipe = words[words.index("|") + 1 :]
        assert pipe[:1] == ["head"], command
        head = int(pipe[1].lstrip("-"))
        words = words[: words.index("|")]
    for w in words[1:]:
        if w.endswith((".mcap", ".h5")) and not (folder / w).exists() and w not in done:
            if words[words.index(w) - 1] != "-o":
                done.add(w)
                _run(_maker(w), folder, done)
    res = CliRunner().invoke(main, words[1:])
    assert res.exit_code == 0, f"{command}: {res.output}"
    stdout = res.stdout
    if head is not None:
        stdout = "".join(stdout.splitlines(keepends=True)[:head])
    if redirect is not None:
        (folder / redirect).write_text(stdout)
        stdout = ""
    return stdout, res.stderr


def _python_snippets() -> list[str]:
    return [body for lang, body in _blocks() if lang == "python"]


def test_the_readme_has_snippets():
    assert len(_python_snippets()) >= 1
    assert any(c.startswith("radarcli targets") for c, _ in _commands())


@pytest.mark.parametrize("snippet", _python_snippets())
def test_python_snippet_runs_after_its_commands(snippet, tmp_path, monkeypatch):
    pytest.importorskip("xarray")
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)
    done: set[str] = set()
    for name in sorted(set(re.findall(r"\"([\w.-]+\.(?:h5|mcap|toml))\"", snippet))):
        _run(_maker(name), tmp_path, done)
    scope: dict[str, object] = {}
    try:
        exec(compile(snippet, "README.md", "exec"), scope)
    finally:
        plt.close("all")
    if "tg" in scope:  # the xarray snippet: the targets of the side-by-side cars at 50 m
        assert abs(scope["tg"]["range"].iloc[-1] - 50.0) < 1.0  # type: ignore[index]


def test_look_at_the_results_commands_print_what_the_readme_shows(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    monkeypatch.chdir(tmp_path)
    done: set[str] = set()
    looks = [(c, s) for c, s in _commands() if c.split()[1] in ("targets", "plot")]
    assert len(looks) >= 4
    for command, shown in looks:
        stdout, stderr = _run(command, tmp_path, done)
        if command.split()[1] == "targets" and shown:
            assert stdout.splitlines() == shown, command
        if command.split()[1] == "plot":
            assert stderr.splitlines() == shown, command
    assert (tmp_path / "sbs.png").read_bytes().startswith(b"\x89PNG")
    assert (tmp_path / "last.csv").read_text().startswith("cycle,time_s,track_id,range_m,")
