"""``vpf paper``: bad arguments give one line and exit 2 (outputs are tested with the paper's
claims in tests/validation/paper, which reuse their simulations)."""

from vpf_sym.cli import main


def test_paper_out_is_a_file_exits_2(tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("x")
    assert main(["paper", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert "is not a folder" in err and "Traceback" not in err and err.count("\n") == 1


def test_paper_jobs_must_be_positive(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--jobs", "0"]) == 2
    assert "--jobs must be >= 1" in capsys.readouterr().err


def test_paper_requires_out(capsys):
    assert main(["paper"]) == 2
    assert "--out" in capsys.readouterr().err
