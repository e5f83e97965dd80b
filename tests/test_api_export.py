"""REST export (issue 21): ``GET /planners/{name}/export`` and ``POST /planners/export``
answer a Nav2 or move_base parameter file as ``application/yaml``; 404 for an unknown
planner, 422 naming why for a preset the target cannot run."""

from __future__ import annotations

import pytest
import yaml
from fastapi.testclient import TestClient

from app.api import create_app
from mcdwa import make_planner
from mcdwa.bridge import export_move_base, export_nav2
from tests.conftest import TEST_TIME_LIMITS


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(**TEST_TIME_LIMITS)) as test_client:
        yield test_client


def follow(tree):
    return tree["controller_server"]["ros__parameters"]["FollowPath"]


def test_get_export_is_the_cli_export_as_yaml(client):
    answer = client.get("/planners/dwb/export", params={"robot": "turtlebot3",
                                                         "distro": "jazzy"})
    assert answer.status_code == 200
    assert answer.headers["content-type"].startswith("application/yaml")
    tree, lost = export_nav2(make_planner("dwb", robot="turtlebot3"), distro="jazzy")
    assert yaml.safe_load(answer.text) == tree
    # what Nav2 has no key for is said on top, as comments
    assert [f"# not exported: {line}" for line in lost] == [
        line for line in answer.text.splitlines() if line.startswith("# not exported")]
    assert follow(yaml.safe_load(answer.text))["max_vel_x"] == 0.26  # turtlebot3's limit


def test_get_export_mppi_per_distro_and_move_base(client):
    humble = yaml.safe_load(client.get("/planners/mppi/export?distro=humble").text)
    rolling = yaml.safe_load(client.get("/planners/mppi/export?distro=rolling").text)
    assert follow(humble)["motion_model"] == "DiffDrive"
    assert follow(rolling)["diff_drive"] == {"plugin": "mppi::DiffDriveMotionModel"}
    answer = client.get("/planners/ros-dwa/export", params={"format": "move-base"})
    assert answer.status_code == 200
    assert yaml.safe_load(answer.text) == export_move_base(make_planner("ros-dwa"))[0]


@pytest.mark.parametrize(("url", "status", "kind", "words"), [
    ("/planners/nope/export", 404, "not_found", "unknown planner 'nope'"),
    ("/planners/mc-dwa/export", 422, "not_exportable",
     "planner mc-dwa: Nav2 has no plugin for it: terms dual_heading"),
    ("/planners/ros-dwa/export", 422, "not_exportable", "aggregation 'max'"),
    ("/planners/dwa/export?format=move-base", 422, "not_exportable",
     "base_local_planner cannot run it"),
    ("/planners/dwb/export?distro=foxy", 422, "literal_error", "'humble', 'jazzy'"),
    ("/planners/dwb/export?robot=r2d2", 422, "unknown_robot", "unknown robot 'r2d2'"),
    ("/planners/mppi/export?robot=r2d2", 422, "unknown_robot", "unknown robot 'r2d2'"),
    ("/planners/mppi/export?robot=..%2Fetc%2Frobot.yaml", 422, "unknown_robot",
     "unknown robot '../etc/robot.yaml'"),  # a path is not read on the server
])
def test_export_refusals_say_why_in_json(client, url, status, kind, words):
    answer = client.get(url)
    assert answer.status_code == status
    assert answer.headers["content-type"] == "application/problem+json"
    problem = answer.json()
    assert problem["type"] == f"urn:mcdwa:problem:{kind}"
    assert words in problem["detail"]


def test_post_export_of_a_posted_preset(client):
    preset = make_planner("dwb").to_preset(name="my-dwb").to_dict()
    preset["robot"] = "jackal-barn"
    answer = client.post("/planners/export", json={"planner": preset, "distro": "kilted"})
    assert answer.status_code == 200, answer.text
    tree = yaml.safe_load(answer.text)
    assert follow(tree)["max_vel_x"] == 0.5  # jackal-barn's limit
    assert follow(tree)["BaseObstacle.scale"] == 0.02
    # a posted MPPI preset, with another batch size
    mppi = make_planner("mppi", batch_size=500).to_preset(name="my-mppi").to_dict()
    answer = client.post("/planners/export", json={"planner": mppi, "distro": "jazzy"})
    assert answer.status_code == 200, answer.text
    assert follow(yaml.safe_load(answer.text))["batch_size"] == 500
    # refused presets and bad bodies: 422 with the reason
    mc = make_planner("mc-dwa").to_preset().to_dict()
    refused = client.post("/planners/export", json={"planner": mc})
    assert refused.status_code == 422
    assert refused.json()["type"] == "urn:mcdwa:problem:not_exportable"
    assert refused.json()["errors"][0]["loc"] == ["body", "planner"]
    bad = client.post("/planners/export", json={"planner": {**mppi, "mppi": {"batch_size": 0}}})
    assert bad.status_code == 422 and "batch_size" in bad.json()["detail"]


def local_costmap(tree):
    return tree["local_costmap"]["local_costmap"]["ros__parameters"]


def test_export_of_an_mppi_preset_on_a_robot_profile(client):
    # the MPPI preset on the profile, as mcdwa export nav2 mppi --robot does: the profile's
    # limits and accelerations, its footprint polygon, CostCritic checking the footprint
    from mcdwa.dwa.robots import ROBOTS

    answer = client.get("/planners/mppi/export", params={"robot": "jackal-barn",
                                                          "distro": "jazzy"})
    assert answer.status_code == 200, answer.text
    tree = yaml.safe_load(answer.text)
    assert tree == export_nav2(make_planner("mppi", robot="jackal-barn"), distro="jazzy")[0]
    jackal = ROBOTS["jackal-barn"].to_dict()
    follow_path = follow(tree)
    assert (follow_path["vx_min"], follow_path["vx_max"], follow_path["wz_max"]) == (
        jackal["v_min"], jackal["v_max"], jackal["yaw_rate_max"])  # mppi: -0.35, 0.5, 1.9
    assert (follow_path["ax_max"], follow_path["az_max"]) == (10.0, 20.0)
    assert follow_path["CostCritic"]["consider_footprint"] is True
    assert follow_path["batch_size"] == 2000 and follow_path["model_dt"] == 0.05
    costmap = local_costmap(tree)
    assert yaml.safe_load(costmap["footprint"]) == jackal["footprint"]
    assert costmap["footprint_padding"] == jackal["footprint_padding"]
    # a disc robot (turtlebot3): its radius, CostCritic's centre check
    disc = follow(yaml.safe_load(client.get("/planners/mppi-table-i/export",
                                            params={"robot": "turtlebot3"}).text))
    assert disc["CostCritic"]["consider_footprint"] is False
    assert disc["vx_max"] == ROBOTS["turtlebot3"].to_dict()["v_max"]
    # posted: an MPPI preset with robot in the body, and one that names its robot
    mppi = make_planner("mppi", batch_size=500).to_preset(name="my-mppi").to_dict()
    posted = client.post("/planners/export", json={"planner": mppi, "distro": "jazzy",
                                                   "robot": "jackal-barn"})
    assert posted.status_code == 200, posted.text
    assert follow(yaml.safe_load(posted.text))["vx_max"] == 0.5
    assert follow(yaml.safe_load(posted.text))["batch_size"] == 500
    on_jackal = make_planner("mppi", robot="jackal-barn").to_preset(name="j").to_dict()
    assert on_jackal["robot"] == "jackal-barn"
    named = client.post("/planners/export", json={"planner": on_jackal, "distro": "jazzy"})
    assert named.status_code == 200, named.text
    assert yaml.safe_load(named.text) == tree
    for body, loc in (({"planner": mppi, "robot": "r2d2"}, ["body", "robot"]),
                      ({"planner": {**on_jackal, "robot": "/tmp/x.yaml"}},
                       ["body", "planner", "robot"])):
        refused = client.post("/planners/export", json=body)
        assert refused.status_code == 422 and refused.json()["errors"][0]["loc"] == loc
        assert refused.json()["type"] == "urn:mcdwa:problem:unknown_robot"
