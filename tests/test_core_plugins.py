"""The plugin contract: entry points, --plugin files, collisions and broken plugins."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from stt_bench.contract.tracker import ParameterError, build_params, describe_params
from stt_bench.registry import PluginWarning, Registry, RegistryError
from tests.conftest import REPO, TESTS, TOY_PLUGIN, run_cli

EXAMPLE = REPO / "docs" / "examples" / "stt-bench-ncc"


def test_plugin_file_contributes_trackers_and_datasets(toy_registry: Registry) -> None:
    assert {"toy-static", "toy-sleep", "toy-walk", "toy-raise"} <= set(toy_registry.trackers())
    assert {"toy", "toy-hd"} <= set(toy_registry.datasets())
    assert toy_registry.tracker_spec("toy-sleep").source == str(TOY_PLUGIN)


def test_name_collision_names_both_sources() -> None:
    reg = Registry([str(TOY_PLUGIN), str(TESTS / "plugins" / "clash_plugin.py")],
                   entry_point_plugins=False, env=False)
    with pytest.raises(RegistryError) as err:
        reg.trackers()
    message = str(err.value)
    assert "toy-static" in message
    assert "toy_plugin.py" in message and "clash_plugin.py" in message


def test_broken_plugin_is_one_warning_and_the_rest_works() -> None:
    broken = TESTS / "plugins" / "broken_plugin.py"
    with pytest.warns(PluginWarning, match="broken_plugin.py.*broken on purpose"):
        reg = Registry([str(broken), str(TOY_PLUGIN)], entry_point_plugins=False, env=False)
    assert len(reg.problems) == 1
    assert "toy-walk" in reg.trackers()


def test_broken_plugin_on_the_command_line_is_one_line(tmp_path: Path) -> None:
    broken = TESTS / "plugins" / "broken_plugin.py"
    proc = run_cli("list", "trackers", "--plugin", str(broken), "--plugin", str(TOY_PLUGIN))
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "broken_plugin" in ln]
    assert len(lines) == 1 and "ImportError: this plugin is broken on purpose" in lines[0]
    assert "toy-walk" in proc.stdout


def test_env_var_registers_plugins() -> None:
    proc = run_cli("list", "trackers", env={"STT_BENCH_PLUGINS": str(TOY_PLUGIN)})
    assert proc.returncode == 0, proc.stderr
    assert "toy-sleep" in proc.stdout


def test_unknown_tracker_is_a_clear_usage_error(toy_root: Path) -> None:
    proc = run_cli("run", "--trackers", "nope", "--dataset", "toy", "--root", str(toy_root),
                   "--plugin", str(TOY_PLUGIN))
    assert proc.returncode == 2
    assert "unknown tracker 'nope'" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_params_are_parsed_by_type_and_wrong_ones_are_clear(toy_registry: Registry) -> None:
    spec = toy_registry.tracker_spec("toy-sleep")
    assert build_params(spec, {"delay": "0.5", "scale": "3"}) == spec.params(0.5, 3)
    with pytest.raises(ParameterError, match=r"no parameter 'nope'.*delay, scale"):
        build_params(spec, {"nope": "1"})
    with pytest.raises(ParameterError, match=r"toy-sleep\.scale: expected an integer, got 'x'"):
        build_params(spec, {"scale": "x"})
    assert describe_params(spec.params) == [("delay", "float", 0.01), ("scale", "int", 1)]


@pytest.fixture(scope="module")
def example_installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example third-party package, pip-installed into its own folder."""
    import shutil

    source = tmp_path_factory.mktemp("src") / EXAMPLE.name  # builds write beside the sources
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info"))
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                    "--no-build-isolation", "--target", str(target), str(source)],
                   check=True, capture_output=True, timeout=300)
    return target


@pytest.mark.slow
def test_example_package_registers_by_entry_point(example_installed: Path,
                                                  toy_root: Path, tmp_path: Path) -> None:
    env = {"PYTHONPATH": str(example_installed)}
    listed = run_cli("list", "trackers", env=env)
    assert listed.returncode == 0, listed.stderr
    assert any(ln.startswith("ncc ") for ln in listed.stdout.splitlines())
    proc = run_cli("run", "--trackers", "ncc", "--dataset", "toy", "--root", str(toy_root),
                   "--results", str(tmp_path), "--plugin", str(TOY_PLUGIN), "--quiet", env=env)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "toy" / "ncc" / "toy00.txt").is_file()


def test_example_package_registers_its_experiment_by_entry_point(
        example_installed: Path) -> None:
    listed = run_cli("list", "experiments", env={"PYTHONPATH": str(example_installed)})
    assert listed.returncode == 0, listed.stderr
    rows = [ln.split() for ln in listed.stdout.splitlines()]
    assert ["halves", "ncc-halves"] in [r[:2] for r in rows]
    assert {"ope", "tre", "sre", "realtime", "vot-supervised"} <= {r[0] for r in rows}


@pytest.mark.slow
def test_example_module_registers_by_plugin_option(toy_root: Path, tmp_path: Path) -> None:
    module = EXAMPLE / "stt_ncc" / "plugin.py"
    proc = run_cli("run", "--trackers", "ncc", "--set", "ncc.search=3", "--dataset", "toy",
                   "--root", str(toy_root), "--results", str(tmp_path), "--quiet",
                   "--plugin", str(module), "--plugin", str(TOY_PLUGIN))
    assert proc.returncode == 0, proc.stderr
    import json

    manifest = json.loads((tmp_path / "toy" / "ncc" / "run.json").read_text())
    assert manifest["params"] == {"search": 3.0, "learning_rate": 0.1}


def test_a_hook_returning_the_wrong_type_is_one_warning(tmp_path: Path) -> None:
    bad = tmp_path / "wrong_type_plugin.py"
    bad.write_text("import stt_bench\n\n@stt_bench.hookimpl\ndef stt_bench_trackers():\n"
                   "    return ['not a spec']\n")
    with pytest.warns(PluginWarning, match="returned str from stt_bench_trackers, expected "
                                           "TrackerSpec"):
        reg = Registry([str(bad), str(TOY_PLUGIN)], entry_point_plugins=False, env=False)
        trackers = reg.trackers()
    assert "toy-walk" in trackers and len(reg.problems) == 1


# --- command line actions (the stt_bench_cli_commands hook) -----------------------------------

HELLO_PLUGIN = '''\
import stt_bench
from stt_bench.contract.hookspecs import CommandSpec


def _arguments(parser):
    parser.add_argument("--who", default="world")


def _run(args):
    print(f"hello {args.who}")
    return 3


@stt_bench.hookimpl
def stt_bench_cli_commands():
    return [CommandSpec(name="hello", help="say hello", arguments=_arguments, run=_run)]
'''


def _plugin_file(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    return path


def test_a_plugin_adds_an_action_under_dataset(tmp_path: Path) -> None:
    hello = _plugin_file(tmp_path, "hello_plugin", HELLO_PLUGIN)
    proc = run_cli("dataset", "--plugin", str(hello), "hello", "--who", "you")
    assert (proc.returncode, proc.stdout, proc.stderr) == (3, "hello you\n", "")
    proc = run_cli("dataset", "--help", env={"STT_BENCH_PLUGINS": str(hello)})
    assert proc.returncode == 0, proc.stderr
    assert "say hello" in proc.stdout and "generate" in proc.stdout  # stt_synth's, by entry point
    reg = Registry([str(hello)], entry_point_plugins=False, env=False)
    spec = reg.commands()["dataset hello"]
    assert spec.source == str(hello) and spec.command == "dataset hello"


def test_broken_action_plugins_are_one_warning_each_and_the_rest_load(tmp_path: Path) -> None:
    hook = "import stt_bench\nfrom stt_bench.contract.hookspecs import CommandSpec\n\n" \
           "@stt_bench.hookimpl\ndef stt_bench_cli_commands():\n"
    broken = {
        "raising": hook + "    raise RuntimeError('no commands today')\n",
        "wrong_type": hook + "    return ['not a spec']\n",
        "bad_group": hook + "    return [CommandSpec('x', 'x', print, group='run')]\n",
        "bad_options": hook + "    return [CommandSpec('opts', 'o', print, "
                              "arguments=lambda p: p.add_argument('-h'))]\n",
        "clashing": hook + "    return [CommandSpec('import', 'i', print)]\n",
    }
    args: list[str] = []
    for name, text in broken.items():
        args += ["--plugin", str(_plugin_file(tmp_path, f"{name}_plugin", text))]
    hello = _plugin_file(tmp_path, "hello_plugin", HELLO_PLUGIN)
    proc = run_cli("dataset", *args, "--plugin", str(hello), "hello")
    assert proc.returncode == 3 and proc.stdout == "hello world\n", proc.stderr
    lines = proc.stderr.splitlines()
    for name, expected in [("raising", "RuntimeError: no commands today"),
                           ("wrong_type", "returned str from stt_bench_cli_commands"),
                           ("bad_group", "group 'run' is not one of dataset"),
                           ("bad_options", "failed to add the options of `dataset opts`"),
                           ("clashing", "adds `dataset import`, which stt-bench already has")]:
        mine = [ln for ln in lines if f"{name}_plugin" in ln]
        assert len(mine) == 1 and expected in mine[0], proc.stderr
    assert len(lines) == len(broken) and "Traceback" not in proc.stderr


def test_two_plugins_adding_one_action_is_an_error_naming_both(tmp_path: Path) -> None:
    one = _plugin_file(tmp_path, "hello_plugin", HELLO_PLUGIN)
    two = _plugin_file(tmp_path, "hello_again", HELLO_PLUGIN)
    proc = run_cli("dataset", "--plugin", str(one), "--plugin", str(two), "hello")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "two command line actions are named 'dataset hello'" in proc.stderr
    assert "hello_plugin.py" in proc.stderr and "hello_again.py" in proc.stderr


def test_help_loads_no_plugin_and_the_core_imports_none() -> None:
    code = ("import sys; from stt_bench.cli.app import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('stt_') "
            "and not m.startswith('stt_bench')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.stdout.strip().splitlines()[-1] == "[]", proc.stdout + proc.stderr
    # the rule behind it: nothing under stt_bench/ imports a plugin package, even lazily
    import ast
    import tomllib

    found = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    plugins = {p.rstrip("*") for p in found["packages"]["find"]["include"]} - {"stt_bench"}
    assert "stt_synth" in plugins
    offenders = []
    for path in sorted((REPO / "stt_bench").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{path.relative_to(REPO)}: {n}" for n in names
                          if n.split(".")[0] in plugins]
    assert offenders == []


def test_list_trackers_verbose_says_which_weights_the_mdnet_variants_run() -> None:
    proc = run_cli("list", "trackers", "-v")
    assert proc.returncode == 0, proc.stderr
    block = proc.stdout.split("\nours ", 1)[1].split("\nours-noinst", 1)[0]
    weights = [line.strip() for line in block.splitlines() if line.strip().startswith("weights:")]
    assert len(weights) == 1 and "weights/ours" in weights[0]
    plain = run_cli("list", "trackers").stdout
    assert "weights:" not in plain  # the one-line listing stays one line per tracker
