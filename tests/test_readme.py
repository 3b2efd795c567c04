"""The README's set-up commands and the CI script stay in step."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def setup_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    start = lines.index("```bash")
    return lines[start + 1], lines[start + 2]


def test_readme_starts_with_two_setup_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert lines[0].startswith("# ")
    main, tests = setup_commands()
    assert main.startswith("pip install") and "bipedknee study" in main
    assert tests.startswith("pip install") and "pytest" in tests


def test_ci_runs_the_readme_test_command():
    _, tests = setup_commands()
    script = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in script


def test_cli_has_the_main_job():
    from bipedknee.cli import build_parser

    args = build_parser().parse_args(["study"])
    assert args.speed_min == 0.4 and args.speed_max == 1.4 and args.speed_step == 0.1
    assert args.robots == ["revolute", "fourbar"] and args.out == "results"
