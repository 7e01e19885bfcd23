"""MoveIt's SRDF ``disable_collisions``: the pairs a self-collision check leaves out."""

from __future__ import annotations

import pytest

from poecal.errors import ModelError
from poecal.io.srdf import srdf_disabled_pairs
from poecal.io.urdf import urdf_links


def test_the_panda_srdf(erd_robots):
    srdf = erd_robots / "panda_description" / "srdf" / "panda.srdf"
    links = urdf_links(erd_robots / "panda_description" / "urdf" / "panda.urdf")
    pairs = srdf_disabled_pairs(srdf, links)
    assert len(pairs) == 35 and ("panda_hand", "panda_leftfinger") in pairs
    assert all(a in links and b in links for a, b in pairs)


@pytest.mark.parametrize(("text", "message"), [
    ("<robot><disable_collisions link1='a'/></robot>", "line 1: <disable_collisions> needs "
     "link1"),
    ("<robot>\n\n<disable_collisions link1='a' link2='zz'/></robot>",
     "line 3: the link 'zz' is not a link of the URDF"),
    ("<srdf/>", "not an SRDF"),
    ("<robot>", "invalid XML"),
])
def test_bad_srdfs_are_one_line(tmp_path, text, message):
    p = tmp_path / "r.srdf"
    p.write_text(text)
    with pytest.raises(ModelError) as e:
        srdf_disabled_pairs(p, ["a", "b"])
    assert str(e.value).startswith(f"{p}: ") and message in str(e.value), str(e.value)


def test_no_links_given_reads_every_pair(tmp_path):
    p = tmp_path / "r.srdf"
    p.write_text("<robot><disable_collisions link1='a' link2='b' reason='Never'/>"
                 "<group name='arm'/></robot>")
    assert srdf_disabled_pairs(p) == (("a", "b"),)
