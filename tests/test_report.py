"""The report stage: report.html / report.md of a run folder, and python -m hzd_mj.compare."""

from __future__ import annotations

import base64
import html as html_mod
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end-to-end runs of the command (the fast subset leaves them out)

from hzd_mj.errors import SpecError
from hzd_mj.product.report import compare, document, report

ROOT = Path(__file__).resolve().parents[1]

RUNS = {
    # name: (gait file, expected exit code of python -m hzd_mj.run)
    "optimized": ("optimized.json", 0),
    "mujoco_default": ("optimized_mujoco_default.json", 1),  # MuJoCo falls
    "seed_phase_guard": ("seed_phase_guard.json", 1),  # not physical, sinks, MuJoCo falls
}

EXTERNAL = re.compile(r"""(?:\b(?:src|href|srcset|poster|data|action)\s*=\s*["']?\s*(?:https?:)?//)|(?:url\(\s*["']?\s*(?:https?:)?//)|@import""", re.I)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """The three example run folders at 3 steps, made in parallel.

    --steps does not cap a gait file's own mujoco.steps (20 in the optimized examples), so the
    gait files are copied with mujoco.steps = 3; everything else is the shipped file.
    """
    base = tmp_path_factory.mktemp("runs")
    procs = {}
    for name, (gait, _) in RUNS.items():
        raw = json.loads((ROOT / "gaits" / gait).read_text())
        if "steps" in raw.get("mujoco", {}):
            raw["mujoco"]["steps"] = 3
        gait_path = base / gait
        gait_path.write_text(json.dumps(raw, indent=2))
        cmd = [sys.executable, "-m", "hzd_mj.run", str(gait_path), "--out", str(base / name), "--steps", "3", "--no-video", "--quiet"]
        procs[name] = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = {}
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == RUNS[name][1], f"{name}: exit {proc.returncode}\n{stderr}"
        assert (base / name / "metrics.json").is_file(), stderr
        out[name] = base / name
    return out


@pytest.fixture(scope="module")
def reports(runs) -> dict[str, tuple[Path, Path]]:
    return {name: report.write_report(path) for name, path in runs.items()}


def _pngs(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.png"))


@pytest.mark.parametrize("name", list(RUNS))
def test_report_html_is_self_contained_and_embeds_every_figure(runs, reports, name):
    html_path, md_path = reports[name]
    assert html_path == runs[name] / "report.html" and html_path.is_file()
    assert md_path == runs[name] / "report.md" and md_path.is_file()
    text = html_path.read_text()
    assert "http://" not in text and "https://" not in text
    assert not EXTERNAL.search(text), EXTERNAL.search(text).group(0)
    srcs = re.findall(r"""\bsrc\s*=\s*["']([^"']*)""", text)
    assert all(s.startswith("data:image/png;base64,") or s.endswith(".mp4") for s in srcs), [s[:40] for s in srcs]
    pngs = _pngs(runs[name])
    assert pngs, "the run wrote no figure"
    for png in pngs:
        assert base64.b64encode(png.read_bytes()).decode("ascii") in text, f"{png.name} not embedded"
        assert png.name in text  # captioned with its file name
    assert text.count("<img ") == len(pngs)
    assert "[figures '+n+'/'+im.length+' loaded]" in text  # the window-load title script


@pytest.mark.parametrize("name", list(RUNS))
def test_verdicts_come_before_the_figures(reports, name):
    text = reports[name][0].read_text()
    verdicts = text.index('id="verdicts"')
    assert verdicts < text.index("<img "), "verdicts must come before the first figure"
    assert verdicts < text.index('id="what-was-run"') < text.index('id="gait"') < text.index('id="tables"') < text.index('id="figures"')
    md = reports[name][1].read_text()
    assert md.index("## Verdicts") < md.index("![")


@pytest.mark.parametrize("name", list(RUNS))
def test_report_md_links_every_figure(runs, reports, name):
    md = reports[name][1].read_text()
    for png in _pngs(runs[name]):
        assert re.search(r"!\[[^\]]+\]\(" + re.escape(png.name) + r"\)", md), f"{png.name} not linked"
    assert "| quantity | value |" in md and "|---|---|" in md


def test_verdicts_of_the_three_runs(runs, reports):
    opt = reports["optimized"][0].read_text()
    assert "MuJoCo vs ideal impact</b>: within tolerance" in opt
    assert '<li class="bad">' not in opt  # nothing failed

    fell = json.loads((runs["mujoco_default"] / "metrics.json").read_text())["mujoco"]["fall_reason"]
    assert fell
    for path in reports["mujoco_default"]:
        assert html_mod.escape(fell) in path.read_text() or fell in path.read_text()
    default = reports["mujoco_default"][0].read_text()
    assert "outside tolerance" in default and "MuJoCo walk</b>: falls" in default

    seed = reports["seed_phase_guard"][0].read_text()
    seed_fall = json.loads((runs["seed_phase_guard"] / "metrics.json").read_text())["mujoco"]["fall_reason"]
    assert html_mod.escape(seed_fall) in seed
    assert "Sinking per step (analytic)</b>: sinks" in seed and "35.05 mm" in seed
    assert "Physical gait</b>: no" in seed and "the normal force falls to" in seed  # the reason the run stored
    assert "Check failed</b>: physical gait" in seed


def _copy_run(src: Path, dst: Path, metrics: dict | None = None, figures: int = 1) -> Path:
    dst.mkdir()
    for f in ("gait.json", "gait_resolved.json"):
        shutil.copy(src / f, dst / f)
    for png in _pngs(src)[:figures]:
        shutil.copy(png, dst / png.name)
    m = metrics if metrics is not None else json.loads((src / "metrics.json").read_text())
    (dst / "metrics.json").write_text(json.dumps(m))
    return dst


def test_report_without_mujoco_skipped_and_minimal(runs, tmp_path):
    m = json.loads((runs["optimized"] / "metrics.json").read_text())
    no_mj = _copy_run(runs["optimized"], tmp_path / "no_mujoco", {**m, "mujoco": None})
    html_path, md_path = report.write_report(no_mj)
    assert "not run (--no-mujoco)" in html_path.read_text() and "not run (--no-mujoco)" in md_path.read_text()

    skipped = _copy_run(runs["optimized"], tmp_path / "skipped", {**m, "mujoco": {"skipped": "the gait has no periodic orbit to start from"}})
    assert "skipped: the gait has no periodic orbit to start from" in report.write_report(skipped)[0].read_text()

    # only a name: not a metrics.json any run writes (records/metrics.py), refused in one line naming the first key
    # it lacks, and nothing written
    minimal = _copy_run(runs["optimized"], tmp_path / "minimal", {"name": "bare"}, figures=0)
    with pytest.raises(SpecError, match=r"minimal/metrics.json: hzd_mj_version: missing$"):
        report.write_report(minimal)
    assert not (minimal / "report.html").exists() and not (minimal / "report.md").exists()


def test_report_links_videos(runs, tmp_path):
    folder = _copy_run(runs["optimized"], tmp_path / "with_video")
    (folder / "mujoco.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42")
    (folder / "impact_slowmo.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42")
    html_path, md_path = report.write_report(folder)
    text, md = html_path.read_text(), md_path.read_text()
    for name in ("mujoco.mp4", "impact_slowmo.mp4"):
        assert f'<video controls preload="metadata" src="{name}">' in text
        assert f'href="{name}"' in text
        assert f"]({name})" in md
    assert text.index("mujoco.mp4") < text.index("impact_slowmo.mp4")


def test_report_user_errors_name_the_path(tmp_path):
    missing = tmp_path / "nope"
    with pytest.raises(SpecError) as err:
        report.write_report(missing)
    assert str(missing) in str(err.value) and "\n" not in str(err.value)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SpecError) as err:
        report.write_report(empty)
    assert str(empty / "metrics.json") in str(err.value) and "\n" not in str(err.value)
    assert not (empty / "report.html").exists()


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _browser_title(page: Path, tmp_path: Path) -> str:
    binary = _chromium()
    if binary is None:
        pytest.skip("chromium not found: install it with `apt-get update && apt-get install -y --no-install-recommends chromium` (Debian; .ci/run does)")
    cmd = [
        binary, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'chromium-profile'}", "--virtual-time-budget=5000", "--dump-dom", page.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    match = re.search(r"<title>(.*?)</title>", proc.stdout, re.S)
    assert match, proc.stdout[:2000]
    return html_mod.unescape(match.group(1))


def test_report_figures_load_in_headless_chromium(runs, reports, tmp_path):
    title = _browser_title(reports["optimized"][0], tmp_path)
    match = re.search(r"\[figures (\d+)/(\d+) loaded\]$", title)
    assert match, title
    n, m = int(match.group(1)), int(match.group(2))
    assert m == len(_pngs(runs["optimized"])) > 0
    assert n == m, title


def test_compare_two_runs(runs, tmp_path, capsys):
    out = tmp_path / "cmp"
    # written; exit 1 because the mujoco_default run has failed checks (as its own run exits 1)
    assert compare.main([str(runs["optimized"]), str(runs["mujoco_default"]), "--out", str(out)]) == 1
    assert "optimized_mujoco_default" in capsys.readouterr().err
    text = (out / "compare.html").read_text()
    md = (out / "compare.md").read_text()
    for name in ("optimized", "optimized_mujoco_default"):
        assert f"<th>{name}</th>" in text and f"| {name} " in md
    for fig in ("velocity_errors.png", "penetration_sinking.png"):
        assert (out / fig).is_file()
        assert base64.b64encode((out / fig).read_bytes()).decode("ascii") in text
        assert f"]({fig})" in md
    assert "http://" not in text and "https://" not in text and not EXTERNAL.search(text)
    assert "[figures '+n+'/'+im.length+' loaded]" in text
    for name in ("optimized", "mujoco_default"):  # the velocity errors of both presets
        worst = json.loads((runs[name] / "metrics.json").read_text())["mujoco"]["summary"]["worst_velocity_error"]
        assert document.pct(worst) in text
    assert not list(tmp_path.glob(".cmp.*")), "temporary folder left behind"


def test_compare_shows_the_engine_version_and_what_moved(runs, tmp_path):
    """A copy of a run with another MuJoCo version and one moved metric: the comparison shows
    the version as a compared field, and says that exactly that metric moved, and by how much."""
    src = runs["optimized"]
    m = json.loads((src / "metrics.json").read_text())
    a = _copy_run(src, tmp_path / "a", m)
    m2 = json.loads(json.dumps(m))
    m2["environment"]["mujoco"] = "9.9.9"
    m2["mujoco"]["summary"]["period_s"] *= 1.001
    b = _copy_run(src, tmp_path / "b", m2)
    out = tmp_path / "cmp"
    assert compare.main([str(a), str(b), "--out", str(out)]) == 0
    md = (out / "compare.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| MuJoCo version |"))
    assert m["environment"]["mujoco"] in row and "9.9.9" in row
    assert f"mujoco {m['environment']['mujoco']} → 9.9.9" in md
    assert "Inputs (gait_resolved.json): identical" in md
    assert "1 of " in md and "numbers moved" in md
    summary = next(line for line in md.splitlines() if line.startswith("| mujoco.summary |"))
    assert "mujoco.summary.period_s" in summary and "0.001 relative" in summary
    same = compare.metric_changes(m, json.loads(json.dumps(m)))
    assert same.compared == same.identical > 100


def test_compare_bad_input_writes_nothing(runs, tmp_path, capsys):
    out = tmp_path / "cmp_one"
    assert compare.main([str(runs["optimized"]), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert not out.exists()

    empty = tmp_path / "not_a_run"
    empty.mkdir()
    assert compare.main([str(runs["optimized"]), str(empty), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "metrics.json" in err
    assert not out.exists()


def test_compare_refuses_existing_folder_unless_force(runs, tmp_path, capsys):
    """An existing folder is refused; --force replaces a comparison folder hzd_mj wrote, and
    never a folder of someone else's files (issue 10: --force deleted a thesis.tex)."""
    out = tmp_path / "cmp_exists"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    args = [str(runs["optimized"]), str(runs["seed_phase_guard"]), "--out", str(out)]
    assert compare.main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "--force" in err
    assert (out / "keep.txt").exists() and not (out / "compare.html").exists()
    assert compare.main(args + ["--force"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a folder hzd_mj wrote" in err
    assert (out / "keep.txt").read_text() == "x" and not (out / "compare.html").exists()
    ours = tmp_path / "cmp_ours"
    args = [str(runs["optimized"]), str(runs["seed_phase_guard"]), "--out", str(ours)]
    assert compare.main(args) == 1  # written; seed_phase_guard's checks fail (it falls in MuJoCo at once)
    first = (ours / "compare.html").stat().st_ino
    assert compare.main(args + ["--force"]) == 1
    assert (ours / "compare.html").is_file() and (ours / "compare.html").stat().st_ino != first
    assert "seed_phase_guard" in (ours / "compare.html").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp_exists", "cmp_ours"]  # nothing left beside them


def test_compare_cli_default_folder_and_browser(runs, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "hzd_mj.compare", str(runs["optimized"]), str(runs["mujoco_default"])],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 1, proc.stderr  # written, and one of the runs has failed checks
    out = tmp_path / "runs" / "compare_optimized_mujoco_default"  # the folders' names, not the gaits'
    assert str(runs["mujoco_default"]) in proc.stderr  # the failing run named by its folder
    assert (out / "compare.html").is_file() and (out / "compare.md").is_file()
    assert [p.name for p in (tmp_path / "runs").iterdir()] == [out.name]
    title = _browser_title(out / "compare.html", tmp_path)
    assert title.endswith("[figures 2/2 loaded]"), title


def test_compare_default_name_is_truncated():
    long = compare.default_out(["a" * 40, "b" * 40, "c" * 30, "d", "e"])
    assert long.parent == compare.RUNS_DIR and len(long.name) <= len("compare_") + compare.MAX_NAME
    assert long.name.startswith("compare_" + "a" * 24 + "_" + "b" * 24) and long.name.endswith("_more")
    assert compare.default_out(["x", "y"]).name == "compare_x_y"
