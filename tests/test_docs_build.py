"""The API reference builds from the docstrings with pdoc and without a single warning."""

import sys
import textwrap

from dqadmittance import _docs  # pdoc is a test dependency (pyproject's [test] extra)


def test_api_reference_builds_without_warnings(tmp_path):
    problems = _docs.build(tmp_path / "api")
    assert problems == [], "\n".join(problems)
    pages = {p.relative_to(tmp_path / "api").as_posix() for p in (tmp_path / "api").rglob("*.html")}
    # the public API and every layer have a page
    for page in ("dqadmittance.html", "dqadmittance/admittance.html", "dqadmittance/loop.html",
                 "dqadmittance/controllers.html", "dqadmittance/sim/trial.html", "dqadmittance/experiments/config.html"):
        assert page in pages, sorted(pages)
    top = (tmp_path / "api" / "dqadmittance.html").read_text()
    for name in ("Admittance", "ControlLoop", "run_trial", "TrialSpec", "IdealPlant", "make_controller"):
        assert name in top
    # a user finds the URDF arms on the top page: in its text, with a working link, and as a member
    intro = top[:top.index('<section id="robot">')]  # the package docstring, before the members
    assert 'dqa.robot("arm.urdf", effector="tool0")' in intro
    assert 'dqa.from_urdf("arm.urdf", "tool0", armature=0.1)' in intro
    assert '<a href="dqadmittance/robots/urdf.html#from_urdf">dqadmittance.robots.urdf.from_urdf()</a>' in intro
    assert 'id="from_urdf"' in (tmp_path / "api" / "dqadmittance" / "robots" / "urdf.html").read_text()
    assert '<section id="from_urdf">' in top and '<a class="function" href="#from_urdf">from_urdf</a>' in top


def test_a_broken_docstring_or_annotation_is_reported(tmp_path, monkeypatch):
    """The build really collects pdoc's warnings: a module with an unparsable annotation."""
    (tmp_path / "brokendoc.py").write_text(textwrap.dedent('''
        """A module."""

        def f(x: "List[") -> None:
            """Uses an annotation that cannot be parsed."""
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    problems = _docs.build(tmp_path / "api", ["brokendoc"])
    sys.modules.pop("brokendoc", None)
    assert any("brokendoc.f" in p for p in problems), problems


def test_docs_command_exits_1_on_a_warning(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(_docs, "build", lambda out, modules=None: ["UserWarning: something unresolved"])
    assert _docs.main(["--out", str(tmp_path)]) == 1
    assert "something unresolved" in capsys.readouterr().err


def test_documentation_links_point_to_files_in_the_repository():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    docs = sorted((root / "docs").glob("*.md"))
    assert docs
    for page in docs:
        text = page.read_text()
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), f"{page.name}: link to missing {target}"
        assert "shared/" not in re.sub(r"/shared/(results|venv)", "", text), f"{page.name} points outside the repository"
    interfaces = (root / "docs" / "INTERFACES.md").read_text()
    assert "(done)" not in interfaces and "working contract" not in interfaces
