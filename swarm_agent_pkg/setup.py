from glob import glob

from setuptools import find_packages, setup

package_name = "swarm_agent_pkg"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/graphs", glob("graphs/*.edges")),
        ("share/" + package_name + "/sensors", glob("sensors/*.sensors")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="swarm maintainers",
    maintainer_email="swarm@example.org",
    description="Per-robot agent node and the ROS-free estimation and control core.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "agent_node = swarm_agent_pkg.agent_node:main",
            "agent_group = swarm_agent_pkg.agent_node:group_main",
            "weights_tool = swarm_agent_pkg.tools.weights_cli:main",
            "weights_study = swarm_agent_pkg.tools.weights_study:main",
            "lambda2 = swarm_agent_pkg.tools.lambda2_cli:main",
            "localize = swarm_agent_pkg.tools.localize_cli:main",
        ],
    },
)
