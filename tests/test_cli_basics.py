"""The ``vpf`` entry point: help, version, and exit codes for bad invocations."""

from vpf_sym.cli import main


def test_version_exits_zero(capsys):
    assert main(["--version"]) == 0
    assert "vpf_sym" in capsys.readouterr().out


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "usage: vpf" in capsys.readouterr().out


def test_unknown_command_exits_2(capsys):
    assert main(["no-such-command"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err and "Traceback" not in err
