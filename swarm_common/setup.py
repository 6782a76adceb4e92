from setuptools import find_packages, setup

package_name = "swarm_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="swarm maintainers",
    maintainer_email="swarm@example.org",
    description="Shared plumbing of the swarm stack: QoS profiles, node start-up, argument validation.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
