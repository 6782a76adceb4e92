from glob import glob

from setuptools import find_packages, setup

package_name = "vision_localizer_pkg"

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
    description="The overhead camera: ArUco localization, calibration, a rendered simulated camera, and the stand-in.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "localizer_node = vision_localizer_pkg.localizer_node:main",
            "camera_render_node = vision_localizer_pkg.render_node:main",
            "camera = vision_localizer_pkg.camera_cli:main",
        ]
    },
)
