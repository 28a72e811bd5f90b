"""Three machines for real, simulated: network namespaces joined by veth pairs.

The ground station runs in one namespace, a drone node in each of two others, each
node joined to the ground station by its own veth pair (10.231.1.0/24 and
10.231.2.0/24: addresses that exist only inside these namespaces). Creating them needs
root; otherwise the test is skipped and says so.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator

import pytest
from fleet_procs import TOKEN, Fleet, free_port

pytestmark = pytest.mark.slow

SUFFIX = f"{os.getpid() % 100000}"
GROUND, NODE_A, NODE_B = f"spg{SUFFIX}", f"spa{SUFFIX}", f"spb{SUFFIX}"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=10)


def _can_make_namespaces() -> str | None:
    if os.geteuid() != 0:
        return "needs root to create network namespaces and veth pairs"
    if shutil.which("ip") is None:
        return "needs the ip command (iproute2)"
    return None


@pytest.fixture(scope="module")
def namespaces() -> Iterator[dict[str, str]]:
    reason = _can_make_namespaces()
    if reason is not None:
        pytest.skip(f"two machines simulated with network namespaces: {reason}")
    made: list[str] = []
    try:
        for ns in (GROUND, NODE_A, NODE_B):
            _ip("netns", "add", ns)
            made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        addresses = {}
        for index, ns in ((1, NODE_A), (2, NODE_B)):
            node_if, ground_if = f"v{index}n{SUFFIX}", f"v{index}g{SUFFIX}"
            _ip("link", "add", node_if, "type", "veth", "peer", "name", ground_if)
            _ip("link", "set", node_if, "netns", ns)
            _ip("link", "set", ground_if, "netns", GROUND)
            _ip("-n", ns, "addr", "add", f"10.231.{index}.2/24", "dev", node_if)
            _ip("-n", GROUND, "addr", "add", f"10.231.{index}.1/24", "dev", ground_if)
            _ip("-n", ns, "link", "set", node_if, "up")
            _ip("-n", GROUND, "link", "set", ground_if, "up")
            addresses[ns] = f"10.231.{index}.1"
            addresses[f"{ns}-if"] = node_if
        yield addresses
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"two machines simulated with network namespaces: ip failed: {exc.stderr!r}")
    finally:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


def _links(fleet: Fleet) -> dict[str, str]:
    # The ground station's web server listens on its own namespace's loopback.
    code = (
        "import json, urllib.request as u;"
        f"r = u.Request('{fleet.base}/api/fleet', headers={{'Authorization': 'Bearer {TOKEN}'}});"
        "drones = json.load(u.urlopen(r, timeout=5))['drones'];"
        "print(json.dumps({d['name']: d['link'] for d in drones}))"
    )
    done = subprocess.run(
        ["ip", "netns", "exec", GROUND, sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=30,
    )
    return json.loads(done.stdout) if done.returncode == 0 else {}


def test_nodes_in_two_namespaces_reach_the_ground_station_in_a_third(
    namespaces: dict[str, str], tmp_path_factory: pytest.TempPathFactory
) -> None:
    port = 7447
    fleet = Fleet(tmp_path_factory.mktemp("netns"), web_port=free_port())
    try:
        fleet.start_ground(
            listen=[f"tcp/{namespaces[NODE_A]}:{port}", f"tcp/{namespaces[NODE_B]}:{port}"],
            prefix=["ip", "netns", "exec", GROUND],
        )
        for name, ns in (("na", NODE_A), ("nb", NODE_B)):
            fleet.start_node(
                name, connect=[f"tcp/{namespaces[ns]}:{port}"], prefix=["ip", "netns", "exec", ns]
            )
        fleet.wait(lambda: _links(fleet) == {"na": "ok", "nb": "ok"}, 120, "both nodes listed")
        # The network under node A goes silent (no connection is closed): its link is lost,
        # node B's is not, and node A notices that the ground station is gone.
        _ip("-n", NODE_A, "link", "set", namespaces[f"{NODE_A}-if"], "down")
        fleet.wait(lambda: _links(fleet) == {"na": "link lost", "nb": "ok"}, 15, "na link lost")
        fleet.wait(
            lambda: "no ground station" in fleet.nodes["na"].text(), 15, "na hovers on its own"
        )
        assert "no ground station" not in fleet.nodes["nb"].text()
    finally:
        fleet.stop()
