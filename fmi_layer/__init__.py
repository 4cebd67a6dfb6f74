"""The FMI layer every uvcosim FMU plugs into: the C layer in ``src/`` and the generic Python builder.

``src/``: ``fmu_layer.c`` and ``fmu_layer.h`` (one state machine and call-legality table for
both FMI versions, logging, FMU states and their serialisation, String variables),
``fmi2.c`` and ``fmi3.c`` (the thin translations of the two FMI APIs onto the layer),
``fmu_model.h`` (what a model core provides) and ``glibc_compat.h`` (a portable binary).

The Python side, one concept per module: :mod:`.sources` (the layer's files), :mod:`.variables`
(a scalar FMI variable), :mod:`.model_description` (modelDescription.xml with units and
ModelStructure, buildDescription.xml), :mod:`.instantiation` (the instantiation token),
:mod:`.toolchain` (compiler, FMI headers, platform folders), :mod:`.reproducible` (fixed
dates, the reproducible zip), :mod:`.build` (compile and pack one FMU), :mod:`.cache` (where
FMUs are built, rebuilding under the build lock) and :mod:`.command` (``uvcosim build-fmu``); on the host side, :mod:`.host_logger`
(the one FMI 2.0 logger callback a Python process gives fmpy).

A model core (``fmu_plant/``, ``fmu_controllers/``) declares its variables and its FMU and
calls these; this package imports no model core and nothing of the master (``uvcosim.cosim``).
"""
