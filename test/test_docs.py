"""The docs hold together: every relative link and anchor of README.md and docs/*.md resolves,
the parameter tables are the specs' and the launch-argument tables the launch files'
(tools/param_tables.py, tools/launch_tables.py), and the README stays a way in."""

from __future__ import annotations

import ast
import fnmatch
import importlib
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]

_FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.S | re.M)
_CODE = re.compile(r"(`+)(?!`).*?(?<!`)\1(?!`)", re.S)
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.+?)[ \t#]*$", re.M)


def _prose(text: str) -> str:
    """The text without fenced code blocks and code spans (links there are not links)."""
    return _CODE.sub("", _FENCE.sub("", text))


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a heading: markup and punctuation dropped, lowercase, each space
    a '-' (letters, digits, '_' and '-' kept, in any script).

    >>> github_anchor("Node `simulator` (`simulator_node`)")
    'node-simulator-simulator_node'
    >>> github_anchor("Lockstep: deterministic closed loops, faster than real time")
    'lockstep-deterministic-closed-loops-faster-than-real-time'
    >>> github_anchor("With a ROS 2 install (apt)")
    'with-a-ros-2-install-apt'
    """
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link: its text
    text = re.sub(r"<[^>]+>", "", text).replace("`", "").strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown page (a repeated one gets -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    for match in _HEADING.finditer(_FENCE.sub("", path.read_text())):
        base = github_anchor(match[2])
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def links(path: Path) -> list[str]:
    return [m[1] for m in _LINK.finditer(_prose(path.read_text()))]


def broken(path: Path, root: Path = REPO) -> list[str]:
    """The links of ``path`` that lead nowhere: a missing file, or an anchor no heading has
    (paths said relative to ``root``)."""
    bad = []
    for target in links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        if not dest.exists():
            bad.append(f"{target}: no file {dest.relative_to(root) if dest.is_relative_to(root) else dest}")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{target}: no heading with anchor #{anchor} in {dest.relative_to(root)}")
        elif anchor and dest.suffix != ".md":
            bad.append(f"{target}: an anchor into a file that is not Markdown")
    return bad


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_and_anchor_resolves(page):
    assert broken(page) == [], f"{page.relative_to(REPO)} links to nothing"


def test_the_link_check_sees_a_broken_link_and_anchor(tmp_path):
    """The check itself: a missing file, a missing anchor, and what is not a link."""
    (tmp_path / "other.md").write_text("# A `code` title: yes\n\n## Again\n## Again\n")
    page = tmp_path / "page.md"
    page.write_text("[ok](other.md#a-code-title-yes) [ok](other.md#again-1) [ok](#here)\n"
                    "## Here\n[gone](missing.md) [gone](other.md#nope) [web](https://x.org/#y)\n"
                    "`[code](nowhere.md)`\n```\n[block](nowhere.md)\n```\n")
    problems = broken(page, root=tmp_path)
    assert [p.split(":")[0] for p in problems] == ["missing.md", "other.md#nope"]


def _tools():
    sys.path.insert(0, str(REPO))
    try:
        from tools import launch_tables, param_tables
    finally:
        sys.path.remove(str(REPO))
    return param_tables, launch_tables


@pytest.fixture
def param_tables():
    pytest.importorskip("rclpy")  # the specs are rclpy ParamSpecs
    return _tools()[0]


@pytest.fixture
def launch_tables():
    """(tools.param_tables, tools.launch_tables): the launch tables need no rclpy (nor ROS launch)."""
    return _tools()


def test_the_parameter_tables_are_the_specs(param_tables):
    """Every node's parameter table in docs/ is what tools/param_tables.py renders from the
    specs; where one drifted, the message says which and the command that fixes it."""
    problems = param_tables.drift(param_tables.PARAMETER_TABLES)
    assert not problems, "\n".join(problems) + f"\nrun `{param_tables.COMMAND}` to rewrite the tables"


def test_a_drifted_table_is_named_and_rewritten(param_tables):
    page = REPO / "docs" / "interface.md"
    good = page.read_text()
    assert "| `arms` | int | 2 |" in good
    new, problems = param_tables.render({page: good.replace("| `arms` | int | 2 |", "| `arms` | int | 3 |")},
                                        param_tables.PARAMETER_TABLES)
    assert problems == ["docs/interface.md: the table 'fleet parameters' differs from the parameter specs"]
    assert new[page] == good


def test_the_launch_argument_tables_are_the_launch_files(launch_tables):
    """Each launch file's argument table in docs/ is what tools/launch_tables.py renders from the
    records it declares (twor_sim/launch_args.py: what `--show-args` prints); where one drifted,
    the message says which."""
    param_tables, launch = launch_tables
    assert set(launch.TABLES) == {"twor_sim.launch.py arguments", "twor_sim_ros2_control.launch.py arguments"}
    problems = param_tables.drift(list(launch.TABLES))
    assert not problems, "\n".join(problems) + f"\nrun `{param_tables.COMMAND}` to rewrite the tables"


def test_an_edited_launch_description_is_a_named_drift_and_rewritten(launch_tables, monkeypatch):
    """A description edited in twor_sim/launch_args.py (what the launch file declares) and not in
    the docs: the check names the page, the table and the records; the rewrite carries the new text."""
    param_tables, launch = launch_tables
    from twor_sim import launch_args

    was = "The number of simulator + controller pairs, a whole number >= 1."
    assert [a.name for a in launch_args.TWOR_SIM if a.description.startswith(was)] == ["arms"]
    edited = tuple(a._replace(description=a.description.replace(was, "How many arms, a whole number >= 1."))
                   for a in launch_args.TWOR_SIM)
    monkeypatch.setattr(launch_args, "TWOR_SIM", edited)
    name = "twor_sim.launch.py arguments"
    page = REPO / "docs" / "nodes.md"
    new, problems = param_tables.render({page: page.read_text()}, [name])
    assert problems == [f"docs/nodes.md: the table {name!r} differs from twor_sim/launch_args.py's "
                        "TWOR_SIM (the arguments of launch/twor_sim.launch.py)"]
    (row,) = [r for r in new[page].splitlines() if r.startswith("| `arms` |")]
    assert row.startswith("| `arms` | `1` |  | How many arms, a whole number >= 1. More than 1: ")


def test_the_launch_table_renders_cells_literally_and_installed_defaults_as_such(launch_tables, monkeypatch):
    """A record's ``|``, ``*`` and ``<`` are text in the cell, not Markdown; a default in the share
    directory is said as the installed file; an empty default and the choices are code."""
    _, launch = launch_tables
    from twor_sim import launch_args

    monkeypatch.setitem(launch.LAUNCH_FILES, "launch/x.launch.py", "X")
    monkeypatch.setattr(launch_args, "X", (
        launch_args.Argument("file", f"{launch_args.SHARE}/config/x.yaml", "Workers | threads."),
        launch_args.Argument("mode", "", "Under /**/<ns>.", ("", "a")),
    ), raising=False)
    assert launch.table("launch/x.launch.py").splitlines()[2:] == [
        "| `file` | the installed `config/x.yaml` (in `ros2 pkg prefix --share twor_sim`) |  "
        "| Workers \\| threads. |",
        "| `mode` | `''` | `''`, `a` | Under /\\*\\*/\\<ns>. |",
    ]


def test_the_readme_is_a_way_in():
    """At most ~250 lines; what it is in one line, then the two commands (CI runs the second);
    on the first screen a ROS user's path (rosdep, colcon, `ros2 launch`, `ros2 run`) and the
    topics; the architecture page and the docs/ pages linked."""
    text = (REPO / "README.md").read_text()
    lines = text.splitlines()
    assert len(lines) <= 260, f"README.md has {len(lines)} lines"
    assert lines[0] == "# twor_sim" and lines[3] == "", "what it is: one line under the title"
    assert lines[2].startswith("A ROS 2 simulator of the 2R planar arm of *Modern Robotics* ch. 8")
    first_block = re.search(r"```bash\n(.*?)```", text, re.S)[1].splitlines()
    assert [line.split("#")[0].strip() for line in first_block] == ["make run", "make test"]
    assert first_block[0].startswith("make run     # set everything up")
    assert first_block[1] == "make test    # run the whole test suite"
    screen = "\n".join(lines[:50])
    for what in ("rosdep install --from-paths src", "colcon build --packages-select twor_sim",
                 "ros2 launch twor_sim twor_sim.launch.py", "ros2 run twor_sim simulator_node",
                 "`effort_commands`", "`joint_states`"):
        assert what in screen, f"not on the README's first screen (50 lines): {what}"
    linked = {t.partition("#")[0] for t in links(REPO / "README.md")}
    for page in sorted((REPO / "docs").glob("*.md")):
        assert f"docs/{page.name}" in linked, f"README.md does not link docs/{page.name}"


# --- Every name and path the docs give resolves -------------------------------------------

#: A dotted ``twor_sim.`` name (a module, or an attribute of one), not part of a path or a longer word.
_DOTTED = re.compile(r"(?<![\w./-])twor_sim(?:\.[A-Za-z_]\w*)+")
#: File names that look dotted (twor_sim.launch.py, twor_sim.yaml): their last part is a suffix.
_SUFFIXES = {"py", "yaml", "md", "urdf", "xml", "txt", "json", "png", "html"}
#: What git ignores (.gitignore: .venv/, build/, install/, ...): not the repository's, even when there.
_IGNORED = [line.strip().rstrip("/") for line in (REPO / ".gitignore").read_text().splitlines()
            if line.strip() and not line.startswith("#")]
_TOP = [p for p in sorted(REPO.iterdir())
        if p.name != ".git" and not any(fnmatch.fnmatch(p.name, pattern) for pattern in _IGNORED)]
_DIRS, _FILES = ("|".join(re.escape(p.name) for p in _TOP if test(p)) for test in (Path.is_dir, Path.is_file))
#: A repository path: a top-level folder, then its path (``*`` globs allowed), or a top-level file.
_PATH = re.compile(rf"(?<![\w./~$<-])(?:(?:{_DIRS})/[\w.*/-]*|(?:{_FILES}))(?![\w/-])")
#: What looks like a path and is not one: a Gymnasium id (twor_sim/Reach-v0), a file a run writes.
_NOT_PATHS = re.compile(r"twor_sim/\w+-v\d+|bench/results\.json")


def docstrings(path: Path) -> list[tuple[str, str]]:
    """(``path:line``, text) of every docstring of a Python file: module, classes, functions."""
    kinds = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
    nodes = [n for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, kinds)]
    where = path.relative_to(REPO)
    return [(f"{where}:{getattr(n, 'lineno', 1)}", text) for n in nodes
            if (text := ast.get_docstring(n, clean=False))]


def documentation() -> list[tuple[str, str]]:
    """(where, text) of what names the code: README.md, docs/*.md, package.xml, the requirements,
    and the docstrings of the package, the launch files, tools/ and test/."""
    texts = [(str(p.relative_to(REPO)), p.read_text())
             for p in [*PAGES, REPO / "package.xml", *sorted(REPO.glob("requirements*.txt"))]]
    for folder in ("twor_sim", "launch", "tools", "test"):
        for path in sorted((REPO / folder).rglob("*.py")):
            texts += docstrings(path)
    return texts


def resolve(name: str):
    """The object a dotted name names: its longest importable module, then attributes (raises
    ImportError / AttributeError when it names nothing)."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        module = ".".join(parts[:i])
        try:
            obj = importlib.import_module(module)
        except ModuleNotFoundError as e:
            if not (module == e.name or module.startswith(f"{e.name}.")):
                raise  # the module exists, a dependency of it is missing
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(name)


def unresolved(texts: list[tuple[str, str]], root: Path = REPO) -> list[str]:
    """Each dotted ``twor_sim.`` name that names no module or attribute, and each repository path
    that names no file or folder under ``root``, with where it is written."""
    bad = []
    for where, text in texts:
        for name in dict.fromkeys(m[0] for m in _DOTTED.finditer(text)):
            if name.rsplit(".", 1)[1] in _SUFFIXES:
                continue
            try:
                resolve(name)
            except (ImportError, AttributeError) as e:
                bad.append(f"{where}: {name} ({type(e).__name__}: {e})")
        for path in dict.fromkeys(m[0].rstrip(".") for m in _PATH.finditer(text)):
            if not _NOT_PATHS.fullmatch(path) and not any(root.glob(path)):
                bad.append(f"{where}: {path} (no such file or folder)")
    return bad


def test_every_dotted_name_and_repository_path_in_the_docs_resolves():
    """A dotted ``twor_sim.`` name in README.md, docs/ or a docstring imports (or is an attribute of
    what imports), and a path names a file of the repository: moved or renamed code fails here."""
    pytest.importorskip("rclpy")
    pytest.importorskip("gymnasium")
    problems = unresolved(documentation())
    assert not problems, "names and paths that resolve to nothing:\n" + "\n".join(problems)


def test_the_name_check_sees_a_wrong_module_attribute_and_path(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").touch()
    (tmp_path / "launch").mkdir()
    (tmp_path / "launch" / "twor_sim.launch.py").touch()
    text = ("`twor_sim.stamps.stamp_to_ns`, twor_sim.launch_args, docs/ and docs/*.md resolve;\n"
            "twor_sim.stamps.no_such and twor_sim.no_such_module.X, docs/gone.md do not;\n"
            "launch/twor_sim.launch.py, twor_sim.yaml, twor_sim/Reach-v0, ~/twor_sim/x are not names.\n")
    assert unresolved([("page", text)], root=tmp_path) == [
        "page: twor_sim.stamps.no_such (AttributeError: module 'twor_sim.stamps' has no attribute "
        "'no_such')",
        "page: twor_sim.no_such_module.X (AttributeError: module 'twor_sim' has no attribute "
        "'no_such_module')",
        "page: docs/gone.md (no such file or folder)",
    ]


#: Imports whose rosdep key is not their name; and those with no rosdep key (pip: package.xml's comments).
_ROSDEP_KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml", "matplotlib": "python3-matplotlib",
                "pytest": "python3-pytest"}
_NO_ROSDEP_KEY = {"viser", "gymnasium", "numba", "stable_baselines3"}


def imported(folder: Path) -> set[str]:
    """The top-level modules the files under ``folder`` import, outside the standard library and twor_sim."""
    out = set()
    for path in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                out.add(node.module.split(".")[0])
    return out - set(sys.stdlib_module_names) - {"twor_sim"}


def test_package_xml_names_every_dependency_once():
    """What rosdep installs for twor_sim: each package the package imports (builtin_interfaces
    too), none twice."""
    import xml.etree.ElementTree as ET

    keys = [e.text for e in ET.parse(REPO / "package.xml").getroot() if e.tag.endswith("depend")]
    assert len(keys) == len(set(keys)), f"package.xml names a dependency twice: {sorted(keys)}"
    wanted = {_ROSDEP_KEYS.get(m, m) for m in imported(REPO / "twor_sim") - _NO_ROSDEP_KEY}
    assert wanted - set(keys) == set(), "imported by twor_sim/ and not in package.xml"


#: Module docstrings allowed past the limit: the integrators' equations.
_LONG_DOCSTRINGS = {"twor_sim/model/integrators.py"}


def test_every_module_docstring_is_at_most_150_words():
    """A module's docstring says what the module is in a paragraph or two (examples included);
    the rest belongs to the functions it describes, or to docs/."""
    long = {}
    for path in sorted((REPO / "twor_sim").rglob("*.py")):
        where = str(path.relative_to(REPO))
        words = len((ast.get_docstring(ast.parse(path.read_text())) or "").split())
        if words > 150 and where not in _LONG_DOCSTRINGS:
            long[where] = words
    assert long == {}, f"module docstrings over 150 words: {long}"
