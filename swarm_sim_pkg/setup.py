from glob import glob

from setuptools import find_packages, setup

package_name = "swarm_sim_pkg"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/scenarios", glob("scenarios/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="swarm maintainers",
    maintainer_email="swarm@example.org",
    description="Simulator, radio channel, recorder and experiment runner for the swarm stack.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "simulator_node = swarm_sim_pkg.simulator_node:main",
            "radio_node = swarm_sim_pkg.radio_node:main",
            "recorder_node = swarm_sim_pkg.recorder_node:main",
            "target_sensor_node = swarm_sim_pkg.target_sensor_node:main",
            "scene_node = swarm_sim_pkg.scene_node:main",
            "live_node = swarm_sim_pkg.live_node:main",
        ]
    },
)
