# The conda route (Anaconda, Miniconda): conda env create -f environment.yml
# The same packages as requirements.txt. gymnasium and TensorFlow come through
# pip inside conda, where conda-forge's builds lag behind PyPI's.
name: cartpole-kit
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - numpy>=1.26
  - matplotlib>=3.8
  - pytest>=8
  - pytest-xdist>=3
  - pyyaml>=6
  - jsonschema>=4
  - copydetect>=0.5
  - pip:
      - gymnasium[classic-control]>=1.0,<2
      - tensorflow-cpu>=2.16,<3; sys_platform != "darwin"
      - tensorflow>=2.16,<3; sys_platform == "darwin"
      - ml_dtypes>=0.5.1,<0.7  # 0.7.0 imports 1.1 s slower: see requirements.txt
