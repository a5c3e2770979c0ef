"""``retarget check`` refuses a map that maps nothing and warns when under half is mapped; Maya
``node.attribute`` names (``blendShape1.jawOpen``) match on their attribute part."""

from __future__ import annotations

import json

import numpy as np
import yaml
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.retarget.apply import bind_columns
from fdtools.retarget.matching import canonical_key, columns_by_name, match_names
from fdtools.rigs.arkit import ARKIT_52

runner = CliRunner()


def write_map(path, targets: list[str], mapped: dict[str, str]):
    doc = {"format": "fdtools-retarget-map", "version": 1, "name": "test", "source": {"name_set": "arkit52"},
           "target": {"name": "rig", "channels": targets},
           "mappings": [{"target": t, "sources": [mapped[t]] if t in mapped else []} for t in targets]}
    path.write_text(yaml.safe_dump(doc))
    return path


def check(path) -> tuple[int, dict]:
    result = runner.invoke(app, ["retarget", "check", str(path), "--json"])
    return result.exit_code, json.loads(result.stdout)


def test_a_map_of_constants_only_is_an_error(tmp_path):
    code, report = check(write_map(tmp_path / "m.yaml", ["a", "b", "c"], {}))
    assert code == 1 and not report["valid"]
    assert report["problems"] == ["no target channel has a source: all 3 are constants (nothing is mapped; "
                                  "were the names matched? `fdtools retarget init` matches them)"]
    (tmp_path / "rig.txt").write_text("foo\nbar\n")
    init = runner.invoke(app, ["retarget", "init", "--source", "arkit52", "--target", str(tmp_path / "rig.txt"), "--out", str(tmp_path / "i.yaml")])
    assert init.exit_code == 0 and "no target matched a source: `retarget check` refuses this map" in init.output
    assert check(tmp_path / "i.yaml")[0] == 1


def test_under_half_mapped_is_one_warning_listing_the_unmapped(tmp_path):
    code, report = check(write_map(tmp_path / "m.yaml", ["jaw", "b", "c"], {"jaw": "jawOpen"}))
    assert code == 0 and report["valid"]
    assert report["warnings"] == ["only 1 of 3 target channels have a source; constant (unmapped): b, c"]
    code, report = check(write_map(tmp_path / "half.yaml", ["jaw", "blink", "c"], {"jaw": "jawOpen", "blink": "eyeBlinkLeft"}))
    assert code == 0 and report["warnings"] == ["target 'c' has no source: constant 0"]  # 2 of 3: no summary warning


def test_maya_blendshape_attributes_match_on_their_attribute_part(tmp_path):
    maya = [f"blendShape1.{n}" for n in ARKIT_52]
    maya[ARKIT_52.index("eyeBlinkLeft")] = "ns:blendShape1.eyeBlink_L"
    matches = match_names(list(ARKIT_52), maya)
    assert all(m.source == a and m.method in ("canonical", "exact") for m, a in zip(matches, ARKIT_52))
    assert (columns_by_name(list(ARKIT_52), maya) == np.arange(52)).all()
    assert bind_columns(maya, list(ARKIT_52)) == list(ARKIT_52)  # a dataset of blendShape1.* channels feeds an arkit52 map
    # transform attributes keep the node: every Ray control's translateY is a channel of its own
    assert canonical_key("CTRL_jaw.translateY") != canonical_key("CTRL_lip.translateY")
    # the case end to end: init onto a blendShape1.<name> list, then check passes with all mapped
    (tmp_path / "rig.txt").write_text("\n".join(maya) + "\n")
    init = runner.invoke(app, ["retarget", "init", "--source", "arkit52", "--target", str(tmp_path / "rig.txt"), "--out", str(tmp_path / "m.yaml")])
    assert init.exit_code == 0, init.output
    code, report = check(tmp_path / "m.yaml")
    assert code == 0 and report["warnings"] == []
