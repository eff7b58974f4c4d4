"""One user-error type: every module's user-facing error is a UserError, and the CLI turns any
UserError into one line on stderr and exit status 2; the one did-you-mean suggester."""

import pytest

from mjx_walk import cli, configio, engine, inputs, ledger, report, sweep, tune, view_cli
from mjx_walk.sweep import select
from mjx_walk.errors import UserError, did_you_mean

CLASSES = [configio.ConfigError, sweep.SpecError, sweep.SweepError, tune.TuneSpecError, tune.TuneError,
           report.ReportError, ledger.LedgerError, inputs.InputError, engine.DeviceError,
           view_cli.ViewError, cli.UsageError, select.SelectError]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_user_error_is_a_user_error_and_exits_2(cls, monkeypatch, capsys):
    assert issubclass(cls, UserError)

    def boom(a):
        raise cls("the key 'x.y' is wrong")

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    parser._subparsers._group_actions[0].choices["model"].set_defaults(func=boom)
    assert cli.main(["model", "--xml", "-"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "mjx-walk: the key 'x.y' is wrong" and "Traceback" not in err


def test_did_you_mean():
    assert did_you_mean("populaton", ["population", "seed"]) == " (did you mean 'population'?)"
    assert did_you_mean("zzz", ["population", "seed"]) == ""
