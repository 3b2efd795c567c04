"""Project metadata: the licence text, PEP 639 fields, the citation file, and what the wheel ships."""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
import sys
import zipfile
from email.parser import Parser
from pathlib import Path

import pytest

import bipedknee

ROOT = Path(__file__).resolve().parent.parent
tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
yaml = pytest.importorskip("yaml")

#: SHA-256 of https://www.apache.org/licenses/LICENSE-2.0.txt, the canonical Apache-2.0 text.
APACHE_2_0_SHA256 = "cfc7749b96f63bd31c3c42b5c471bf756814053e847c10f3eb003417bc523d30"


def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_license_is_the_complete_apache_2_0_text():
    text = (ROOT / "LICENSE").read_bytes()
    assert hashlib.sha256(text).hexdigest() == APACHE_2_0_SHA256
    sections = re.findall(rb"^\s+(\d)\. [A-Z]", text, re.M)
    assert sections == [str(i).encode() for i in range(1, 10)]


def test_pep_639_license_fields():
    project = pyproject()["project"]
    assert project["license"] == "Apache-2.0"
    assert project["license-files"] == ["LICENSE"]
    assert not any(c.startswith("License ::") for c in project.get("classifiers", []))
    # PEP 639 support (license expression and license-files) arrived in setuptools 77
    requires = pyproject()["build-system"]["requires"]
    (setuptools,) = [r for r in requires if r.startswith("setuptools")]
    minimum = re.fullmatch(r"setuptools>=(\d+)(\.\d+)*", setuptools.replace(" ", ""))
    assert minimum and int(minimum.group(1)) >= 77


def test_citation_file():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0"
    assert cff["type"] == "software" and cff["message"] and cff["authors"]
    assert cff["title"].startswith("bipedknee")
    assert cff["version"] == bipedknee.__version__ == pyproject()["project"]["version"]
    assert cff["license"] == pyproject()["project"]["license"]
    (paper,) = [r for r in cff["references"] if r["type"] == "conference-paper"]
    assert paper["title"] == (
        "Study of different structures of the knee joint for a planar bipedal robot"
    )
    assert [a["family-names"] for a in paper["authors"]] == ["Hamon", "Aoustin"]
    assert paper["year"] == 2009 and "Humanoid Robots" in paper["conference"]["name"]


def test_readme_cites_the_paper():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    citing = readme.split("## Citing", 1)[1].split("\n## ", 1)[0]
    for part in ("Hamon", "Aoustin", "Study of different structures of the knee joint", "2009"):
        assert part in citing.replace("\n> ", " ")
    assert "Humanoid" in citing


@pytest.mark.slow
def test_wheel_ships_the_license_and_its_metadata(tmp_path):
    """Build the wheel as pip does (isolated build with the declared setuptools), from a copy of
    the sources so that the build leaves nothing in the work tree."""
    source = tmp_path / "source"
    ignore = shutil.ignore_patterns(".git", "build", "dist", "*.egg-info", "__pycache__", "_build")
    shutil.copytree(ROOT, source, ignore=ignore)
    out = tmp_path / "wheel"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(source)],
        check=True,
        cwd=tmp_path,
    )
    (wheel,) = out.glob("bipedknee-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
        (license_name,) = [n for n in names if n.endswith(".dist-info/licenses/LICENSE")]
        assert archive.read(license_name) == (ROOT / "LICENSE").read_bytes()
        (metadata_name,) = [n for n in names if n.endswith(".dist-info/METADATA")]
        metadata = Parser().parsestr(archive.read(metadata_name).decode("utf-8"))
    assert tuple(map(int, metadata["Metadata-Version"].split("."))) >= (2, 4)
    assert metadata["License-Expression"] == "Apache-2.0"
    assert metadata.get_all("License-File") == ["LICENSE"]
