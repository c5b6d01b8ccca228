"""The report opened as a user opens it: report.html in headless Chromium, every image decoded, no console error."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import pytest
import yaml

from rimproc.executor import Executor
from simbench import bench
from simbench.renderers import register_renderer

from tests.support import wall_renderer as synth

register_renderer("wall", synth.render)

#: Flags of a quiet, reproducible headless run (no network, no first-run UI, a profile of its own).
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars"]

#: Appended to a copy of the report: records errors and, once loaded, how every image decoded.
PROBE = """<script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push(String(e.message || e.type)), true);
const _err = console.error; console.error = (...a) => { window.__errors.push(a.join(' ')); _err(...a); };
window.addEventListener('load', () => {
  const imgs = Array.from(document.images);
  const out = {images: imgs.length, decoded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
               errors: window.__errors};
  const pre = document.createElement('pre'); pre.id = 'probe'; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _run(browser: str, profile, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([browser, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr",
                           "--v=0", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_report_opens_in_headless_chromium(tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("chromium is not installed (make test-slow installs Debian's package)")
    synth.write_scene(tmp_path / "wall.yaml", distance_m=2.0, width=16, height=12, frames=6, noise_dn=25)
    synth.write_scene(tmp_path / "far.yaml", distance_m=5.5, width=16, height=12, frames=6, amplitude_dn=800)
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"name": "tiny", "renderer": "wall", "frames": 4, "seeds": 4, "scenes": [
        {"name": "near", "scene": "wall.yaml", "seed": 0, "stages": ["decode"]},
        {"name": "far", "scene": "far.yaml", "seed": 10, "stages": ["decode"]}]}, sort_keys=False))
    first = bench.run_bench(suite, tmp_path / "a", executor=Executor("serial"), cache_dir=tmp_path / "c",
                            report=False)
    base = bench.make_baseline(first.results)
    (tmp_path / "baseline.json").write_text(json.dumps(base))
    run = bench.run_bench(suite, tmp_path / "out", baseline_path=tmp_path / "baseline.json",
                          executor=Executor("serial"), cache_dir=tmp_path / "c", seed_offset=100)
    report = run.report_path
    html = report.read_text()
    n_img = html.count("<img ")
    assert n_img >= 5 and "Over seeds" in html and "Mann-Whitney U" in html

    shot = tmp_path / "report.png"
    res = _run(browser, tmp_path / "profile1", f"--screenshot={shot}", "--window-size=1200,2400",
               report.as_uri())
    assert shot.is_file() and shot.stat().st_size > 10_000, res.stderr[-2000:]
    copy = report.with_name("report_probe.html")
    copy.write_text(html.replace("</body>", PROBE + "</body>"))
    res = _run(browser, tmp_path / "profile2", "--virtual-time-budget=10000", "--dump-dom", copy.as_uri())
    m = re.search(r'<pre id="probe">(.*?)</pre>', res.stdout, re.S)
    assert m, res.stderr[-2000:]
    probe = json.loads(m.group(1).replace("&quot;", '"'))
    assert probe == {"images": n_img, "decoded": n_img, "errors": []}
    console = [ln for ln in res.stderr.splitlines() if "CONSOLE" in ln and ("error" in ln.lower())]
    assert console == []
    shutil.copy(shot, report.with_name("report_screenshot.png"))
