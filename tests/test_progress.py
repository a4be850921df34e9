"""Progress that reads well live and saved: the text form's lines say the time left, and a
batch run relays a notebook's progress lines as they are written (issue 23)."""

import nbformat

from aocs_lib import progress
from aocs_lib.report.runner import run_notebook


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_a_line_while_running_says_the_time_left_at_the_rate_so_far(monkeypatch, capsys):
    clock = _Clock()
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    bar = progress.TextProgress(total=100, desc="ensemble", unit="member")
    clock.t = 40.0  # 25 members in 40 s: 75 more at that rate take 120 s
    bar.update(25)
    clock.t = 100.0
    bar.close()
    running, final = capsys.readouterr().out.splitlines()
    assert running == ("ensemble: 25/100 member so far in 40 s (0.625 member/s), "
                       "about 120 s left")
    assert final == "ensemble: 25/100 member in 100 s (0.25 member/s)"  # no estimate at the end


def test_a_bar_without_a_total_gives_no_estimate(monkeypatch, capsys):
    clock = _Clock()
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    bar = progress.TextProgress(desc="search", unit="sim")
    clock.t = 31.0
    bar.update(10)
    assert "left" not in capsys.readouterr().out


def test_a_batch_run_relays_the_notebooks_progress_lines_and_removes_its_file(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    p = nbformat.v4.new_code_cell("profile = 'paper'\nresults_dir = ''\nfigures_dir = ''")
    p.metadata["tags"] = ["parameters"]
    nb.cells = [p, nbformat.v4.new_code_cell(
        "from aocs_lib.progress import tqdm\n"
        "for _ in tqdm(range(3), desc='demo', unit='step'):\n    pass")]
    src = tmp_path / "nb.ipynb"
    nbformat.write(nb, src)
    lines = []
    run_notebook(src, tmp_path / "out" / "nb.ipynb", results_dir=str(tmp_path / "res"),
                 figures_dir=str(tmp_path / "fig"), echo=lines.append)
    assert len(lines) == 1 and lines[0].startswith("demo: 3/3 step in ")
    saved = nbformat.read(tmp_path / "out" / "nb.ipynb", 4).cells[-1].outputs[0]["text"]
    assert saved.strip() == lines[0]  # the same line, in the report
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["nb.ipynb", "nb.run.json"]
