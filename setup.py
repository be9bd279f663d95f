"""One setup.py for two ROS 2 package names: gear_sim (plant, analysis,
recording) and gear_adrc (observer, controller), and a third Python package,
gear_loop (session, reports, evaluation: what needs both), shipped with them.

Works with ``pip install .`` into a virtual environment that has the ROS 2
wheels, and with ``colcon build`` (ament_python) in a ROS 2 workspace.  The
``ros2 run`` executables are small launchers installed as data files under
``lib/<package>/``; plain console commands land in ``bin/``.
"""
from glob import glob

from setuptools import find_packages, setup

VERSION = "0.1.0"

data_files = [
    ("share/ament_index/resource_index/packages",
     ["resource/ament_index/gear_sim", "resource/ament_index/gear_adrc"]),
    ("share/gear_sim", ["package.xml"]),
    ("share/gear_adrc", ["resource/gear_adrc/package.xml"]),
    ("share/gear_sim/msg_configs", sorted(glob("msg_configs/*.yaml"))),
    ("share/gear_sim/msg_configs/gears", sorted(glob("msg_configs/gears/*.yaml"))),
    ("share/gear_sim/msg_configs/tables", sorted(glob("msg_configs/tables/*.csv"))),
    ("share/gear_sim/launch", sorted(glob("launch/*.py"))),
    ("share/gear_sim/foxglove", sorted(glob("layouts/*.json"))),
    ("lib/gear_sim", sorted(glob("launchers/gear_sim/*"))),
    ("lib/gear_adrc", sorted(glob("launchers/gear_adrc/*"))),
]

setup(
    name="gear_sim",
    version=VERSION,
    packages=find_packages(include=["gear_sim", "gear_sim.*", "gear_adrc", "gear_adrc.*",
                                    "gear_loop", "gear_loop.*"]),
    data_files=data_files,
    python_requires=">=3.10",
    install_requires=[
        "numpy>=1.24",
        "scipy>=1.10",
        "numba>=0.58",
        "matplotlib>=3.7",
        "pyyaml>=6",
        "mcap>=1.5",
        "zstandard>=0.21",
        "pyarrow>=14",
        "pint>=0.23",
        "tomli>=2; python_version < '3.11'",
    ],
    zip_safe=False,
    maintainer="gear_adrc maintainers",
    maintainer_email="maintainers@gear-adrc.invalid",
    description="Gear pair nonlinear dynamics and ADRC vibration suppression over ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            # analysis and offline tools: one dispatcher, one module per verb
            # (gear_loop's dispatchers: gear_sim's / gear_adrc's verbs plus report, session, evaluate)
            "gear-sim = gear_loop.cli:sim_main",
            "gear-adrc = gear_loop.cli:adrc_main",
            # the nodes and the recorder, for people without ros2 on PATH
            "gear-plant = gear_sim.nodes.plant:main",
            "gear-controller = gear_adrc.nodes.controller:main",
            "gear-record = gear_sim.cli.record:main",
            "gear-replay = gear_sim.cli.replay:main",
            "gear-session = gear_loop.cli.session:main",
        ],
    },
)
