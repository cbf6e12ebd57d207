"""The world model: terrain, LoRa channel, multicopter kinematics and scenarios.

Pure numpy: no sockets, no MAVLink, no clocks; randomness only through a passed
``numpy.random.Generator`` (or a seed that makes one).
"""

from sitl.world import lora
from sitl.world.channel import Channel, PacketBatch, RadioParams
from sitl.world.terrain import Terrain, TerrainSpec, build_terrain

__all__ = ["Channel", "PacketBatch", "RadioParams", "Terrain", "TerrainSpec", "build_terrain", "lora"]


def __getattr__(name):
    # scenario imports tomllib and is the heavier module; load it on first use
    if name in {"Scenario", "load_scenario", "builtin_scenarios", "ScenarioError"}:
        from sitl.world import scenario

        return getattr(scenario, name)
    raise AttributeError(name)
