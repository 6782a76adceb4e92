from glob import glob

from setuptools import find_packages, setup

package_name = "epuck_bridge_pkg"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="swarm maintainers",
    maintainer_email="swarm@example.org",
    description=("Serial bridge to real e-puck robots (advanced sercom), same topics as the simulator; "
                 "an e-puck emulator on pseudo-terminals."),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bridge_node = epuck_bridge_pkg.bridge_node:main",
            "epuck_emulator = epuck_bridge_pkg.emulator_node:main",
            "probe = epuck_bridge_pkg.tools.probe:main",
        ]
    },
)
