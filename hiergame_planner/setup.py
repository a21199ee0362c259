"""ament_python package hiergame_planner; also installable with `pip install -e`."""
from setuptools import find_packages, setup

PACKAGE = "hiergame_planner"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Hierarchical-game behaviour models (Sarkar and Czarnecki, AAAI 2021): core library, ROS 2 nodes and the hiergame CLI.",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    python_requires=">=3.11",
    zip_safe=True,
    entry_points={"console_scripts": ["hiergame = hiergame_planner.cli:main"]},
)
