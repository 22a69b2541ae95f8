from pathlib import Path

import sumolib

from simulators.sumo import SumoConfig, build_scenario, vehicle_classes
from simulators.sumo.arterial import JUNCTIONS, build_network, generate_demand, plain_network


def test_network_has_seven_signals_and_bottleneck_storage(cache_dir: Path) -> None:
    c = SumoConfig(cache_dir=cache_dir)
    net = sumolib.net.readNet(str(build_network(c.arterial, cache_dir)))
    assert sorted(t.getID() for t in net.getTrafficLights()) == sorted(JUNCTIONS)
    m1 = net.getEdge("m1")
    assert m1.getLaneNumber() == 2
    # 2 lanes of 18 standing vehicles at the 13.5 m jam spacing: storage of 36.
    storage = 2 * m1.getLength() / c.arterial.jam_spacing_m
    assert 35.0 <= storage <= 37.0
    # The main road splits at J3 into routes A and B.
    outs = {e.getID() for e in net.getEdge("m2").getOutgoing()}
    assert outs == {"a3", "b3"}


def test_signal_plan_durations_sum_to_the_cycle(cache_dir: Path) -> None:
    c = SumoConfig(cache_dir=cache_dir)
    tls = plain_network(c.arterial).tls
    net = sumolib.net.readNet(str(build_network(c.arterial, cache_dir)), withPrograms=True)
    for t in net.getTrafficLights():
        program = next(iter(t.getPrograms().values()))
        total = sum(p.duration for p in program.getPhases())
        assert abs(total - 90.0) < 1e-9
    assert 'duration="34.0"' in tls  # the bottleneck's short main green


def test_network_is_cached_by_input_hash(cache_dir: Path) -> None:
    c = SumoConfig(cache_dir=cache_dir)
    first = build_network(c.arterial, cache_dir)
    mtime = first.stat().st_mtime_ns
    assert build_network(c.arterial, cache_dir) == first
    assert first.stat().st_mtime_ns == mtime
    other = c.arterial.model_copy(update={"cycle_s": 100.0})
    assert build_network(other, cache_dir) != first


def test_demand_depends_on_seed_only(cache_dir: Path) -> None:
    a = generate_demand(SumoConfig(seed=5, share=0.0))
    b = generate_demand(SumoConfig(seed=5, share=0.75, kind="cacc"))
    assert a == b
    assert a != generate_demand(SumoConfig(seed=6))
    main = [tr for tr in a if tr.veh_id.startswith("main.")]
    # Poisson demand of 1000 veh/h over the hour; 35 % on route A.
    assert 900 <= len(main) <= 1100
    share_a = sum(tr.route == "A" for tr in main) / len(main)
    assert 0.30 <= share_a <= 0.40
    assert all(tr.depart_s < 3600.0 for tr in a)


def test_equipped_sets_are_nested(cache_dir: Path) -> None:
    trips = build_scenario(SumoConfig(cache_dir=cache_dir, seed=2)).trips
    sets = {
        s: {v for v, k in vehicle_classes(trips, 2, s, "acc").items() if k == "acc"}
        for s in (0.0, 0.25, 0.5, 0.75)
    }
    assert sets[0.0] == set()
    assert sets[0.25] <= sets[0.5] <= sets[0.75]
    frac = len(sets[0.5]) / len(trips)
    assert 0.47 <= frac <= 0.53
