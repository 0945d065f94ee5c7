# SPDX-License-Identifier: GPL-3.0-or-later
"""addon/cli.py's subcommand table (COMMANDS): a command owned by an add-on module gets its own
parser and run function, inside Blender with the add-on loaded.

The command here is a stand-in module put into the add-on's package for the test (the real ones,
import-bvh and retarget, are tested by their owners' tests): what is pinned is the dispatch, its
exit codes and that the built-in commands are untouched by it.
"""
import importlib.util
import os
import sys
import types

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CLI = os.path.join(REPO, "addon", "cli.py")


@pytest.fixture
def cli(marey_addon):
    """cli.py as a module of this process, with a stand-in command 'echo-test' in its table."""
    spec = importlib.util.spec_from_file_location("marey_cli_under_test", CLI)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    calls = []
    fake = types.ModuleType(marey_addon.__name__ + ".echo_test")

    def cli_arguments(parser):
        parser.add_argument("--value", type=int, required=True)
        parser.add_argument("--boom", action="store_true")

    def cli_run(args):
        if args.boom:
            raise ValueError("boom")
        calls.append(args)
        return 7

    fake.cli_arguments, fake.cli_run = cli_arguments, cli_run
    sys.modules[fake.__name__] = fake
    module.COMMANDS["echo-test"] = module.Command("a stand-in command", module="echo_test")
    yield module, calls
    del sys.modules[fake.__name__]


def test_a_module_command_is_parsed_and_run_by_its_module(cli):
    module, calls = cli
    assert module.main(["blender", "--", "echo-test", "--value", "3"]) == 7
    assert len(calls) == 1 and calls[0].value == 3 and calls[0].command == "echo-test"
    assert calls[0].blender is None and calls[0].factory_startup is False  # launch options exist


def test_a_module_command_usage_error_and_bug_exit_two(cli, capsys):
    module, calls = cli
    assert module.main(["blender", "--", "echo-test"]) == 2  # --value missing
    assert module.main(["blender", "--", "echo-test", "--value", "1", "--boom"]) == 2
    err = capsys.readouterr().err
    assert "internal error: ValueError: boom" in err and "Traceback" not in err
    assert calls == []


def test_help_lists_module_commands_beside_the_batch_ones(cli, capsys):
    module, _ = cli
    assert module.main(["blender", "--", "--help"]) == 0
    out = capsys.readouterr().out
    for word in ("bake", "rebake", "compare", "echo-test", "a stand-in command"):
        assert word in out
    assert module.main(["blender", "--", "bake", "--no-such-option", "x.blend"]) == 2
