# rosdep keys that rosdistro's rosdep database does not define (checked against rosdep/base.yaml and
# rosdep/python.yaml): each a pip key, as rosdistro names them (python3-<name>-pip). package.xml uses them.
# Register this file as a rosdep source (README, "Install"):
#   echo "yaml file://$PWD/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-compactor-ros.list
#   rosdep update
python3-dask-pip:
  debian:
    pip:
      packages: [dask, distributed]
  fedora:
    pip:
      packages: [dask, distributed]
  osx:
    pip:
      packages: [dask, distributed]
  ubuntu:
    pip:
      packages: [dask, distributed]
python3-lz4-pip:
  debian:
    pip:
      packages: [lz4]
  fedora:
    pip:
      packages: [lz4]
  osx:
    pip:
      packages: [lz4]
  ubuntu:
    pip:
      packages: [lz4]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  fedora:
    pip:
      packages: [mcap]
  osx:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-scikit-fuzzy-pip:
  debian:
    pip:
      packages: [scikit-fuzzy]
  fedora:
    pip:
      packages: [scikit-fuzzy]
  osx:
    pip:
      packages: [scikit-fuzzy]
  ubuntu:
    pip:
      packages: [scikit-fuzzy]
python3-zstandard-pip:
  debian:
    pip:
      packages: [zstandard]
  fedora:
    pip:
      packages: [zstandard]
  osx:
    pip:
      packages: [zstandard]
  ubuntu:
    pip:
      packages: [zstandard]
