# ejcosim — build, test and benchmark the FMI 2.0 co-simulation FMUs of the TV800.
#
#   make            set up .venv, build the FMUs, run the main job (figures under out/)
#   make test       the test suite (what CI runs)
#   make test-fast  the suite without the tests marked slow (pytest -m "not slow")
#   make fmus       build fmus/*.fmu (FMI 2.0) and fmus/fmi3/*.fmu (FMI 3.0)    make bench   benchmarks
#   make ssp        pack ssp/PTP.ssp, ssp/CP.ssp (FMUs inside), checked against the SSP 1.0 schema;
#                   ssp/fmi3/*.ssp bind the FMI 3.0 FMUs
#   make generate   regenerate the robot model C code and the nominal parameter header (no fit)
#   make lint       ruff                      make clean   remove build products
#   make dist       the sdist and the platform wheel (FMUs, SSP sources, parameter sets inside) in dist/
#   make fuzz       the long fuzz campaign under the complete sanitizers and libFuzzer (needs clang)
#   make fuzz3      the same campaign on the FMI 3.0 entry points

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# .venv's install stamp, a prerequisite of the builds; none when another Python is given
# (`make fmus PY=python3`: the wheel's build in setup.py, whose build environment has fmpy)
STAMP := $(if $(filter $(VENV)/bin/python,$(PY)),$(VENV)/.installed)
export PYTHONPATH := $(CURDIR)/python

# every folder of fmu_src/ with a variable table is an FMU (override: make fmus MODELS="...")
MODELS ?= $(sort $(notdir $(patsubst %/variables.h,%,$(wildcard fmu_src/*/variables.h))))
CC ?= cc
WARN := -Wall -Wextra -Wpedantic -Werror
# Code-generation flags: part of the model. A partner who rebuilds an FMU from its sources/ with
# these flags gets bit-identical results (each .fmu says so in documentation/build.txt).
CFLAGS_CODE := -std=c99 -O3 -fno-math-errno
CFLAGS_FMU := $(CFLAGS_CODE) $(WARN) -fPIC -fvisibility=hidden
# Windows 64-bit binaries (binaries/win64/<id>.dll in the same .fmu), cross-compiled with mingw-w64
# (Debian: gcc-mingw-w64-x86-64) when it is installed; linked without a time stamp in the PE
# header (--no-insert-timestamp), so that a rebuild (the wheel's, from the sdist) gives the same
# bytes. __USE_MINGW_ANSI_STDIO: C99 printf (%zu); -Wno-format: GCC checks format(printf)
# attributes against msvcrt's printf on this target.
WIN64_CC ?= x86_64-w64-mingw32-gcc
WIN64_FOUND := $(shell command -v $(WIN64_CC) 2>/dev/null)
CFLAGS_WIN64_CODE := $(CFLAGS_CODE) -D__USE_MINGW_ANSI_STDIO=1
CFLAGS_WIN64 := $(CFLAGS_WIN64_CODE) $(WARN) -Wno-format
# FMI 2.0 headers come from the installed fmpy package, never from a copy in this repository.
# Asked of $(PY) once, at first use (the venv may not exist yet when the Makefile is read): a
# Python start per compile command would cost 0.2-0.3 s each, 15 s of a build from scratch.
FMI_HEADERS = $(eval FMI_HEADERS := $(shell $(PY) -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"))$(FMI_HEADERS)

COMMON_SRC := fmu_src/common/fmi2_cs.c fmu_src/common/fmu_common.c
COMMON_HDR := $(wildcard fmu_src/common/*.h)
ROBOT_SRC := fmu_src/robot_model/robot_model.c fmu_src/robot_model/tv800_dynamics_gen.c fmu_src/robot_model/rnea_derivatives.c fmu_src/robot_model/tv800_derivatives_gen.c fmu_src/robot_model/elastic_joint.c \
  fmu_src/tv800_fmu/model_checks.c fmu_src/tv800_fmu/model_parameters.c
ROBOT_HDR := $(wildcard fmu_src/robot_model/*.h fmu_src/tv800_fmu/*.h)
INCLUDES = -I$(FMI_HEADERS) -Ifmu_src/common -Ifmu_src/robot_model -Ifmu_src/tv800_fmu
# Every source but the FMI entry points (fmi2_cs.c, fmi3_cs.c: the only ones that include the
# FMU's guid.h) is compiled once per target into build/obj/{host,linux64,win64}/, and linked into
# the FMU's FMI 2.0 and 3.0 binaries in the order of its sources; the framework's fmu_common.c and
# the robot model (SHARED_SRC) into every FMU's. The binaries are byte for byte those of one cc
# call on all the sources.
ENTRY_SRC := fmu_src/common/fmi2_cs.c fmu_src/common/fmi3_cs.c
SHARED_SRC := fmu_src/common/fmu_common.c $(ROBOT_SRC)
ALL_HDR := $(wildcard fmu_src/*/*.h)
# $(call objs,TARGET,SOURCES): SOURCES with all but the entry points replaced by TARGET's objects
objs = $(foreach s,$(2),$(if $(filter $(s),$(ENTRY_SRC)),$(s),build/obj/$(1)/$(s:fmu_src/%.c=%.o)))
# $(call objs_of,TARGET,SOURCES): only those objects (a binary's prerequisites)
objs_of = $(filter %.o,$(call objs,$(1),$(2)))
build/obj/host/%.o: fmu_src/%.c $(ALL_HDR) $(STAMP)
	@mkdir -p $(@D)
	$(CC) -std=c99 -O1 $(WARN) $(INCLUDES) -Ifmu_src/$(*D) -c -o $@ $<
build/obj/linux64/%.o: fmu_src/%.c $(ALL_HDR) $(STAMP)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS_FMU) $(INCLUDES) -Ifmu_src/$(*D) -c -o $@ $<
build/obj/win64/%.o: fmu_src/%.c $(ALL_HDR) $(STAMP)
	@mkdir -p $(@D)
	$(WIN64_CC) $(CFLAGS_WIN64) $(INCLUDES) -Ifmu_src/$(*D) -c -o $@ $<
.PHONY: all setup fmus ssp dist test test-fast bench generate lint clean main fuzz fuzz3 fuzz-objects-gcc fuzz-objects-clang
all: main

setup: $(VENV)/.installed
$(VENV)/.installed: requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -r requirements.txt
	$(VENV)/bin/pip install -q --no-deps -e .
	touch $@

fmus: $(STAMP) $(MODELS:%=fmus/%.fmu) $(MODELS:%=fmus/fmi3/%.fmu)

# Per model: host generator -> modelDescription.xml + guid.h + docs; shared library; sources/.
define MODEL_RULES
$(1)_SRC := $$(wildcard fmu_src/$(1)/*.c)
$(1)_HDR := $$(wildcard fmu_src/$(1)/*.h)
$(1)_ALLSRC := $$(COMMON_SRC) $$(ROBOT_SRC) $$($(1)_SRC)
$(1)_DEPS := $$($(1)_ALLSRC) fmu_src/common/gen_model_description.c $$(COMMON_HDR) $$(ROBOT_HDR) $$($(1)_HDR) $(STAMP)

build/$(1)/gen_model_description: $$($(1)_DEPS) $$(call objs_of,host,$$($(1)_ALLSRC))
	@mkdir -p $$(@D)
	$$(CC) -std=c99 -O1 $$(WARN) $$(INCLUDES) -Ifmu_src/$(1) -Ibuild/$(1) -o $$@ \
	  fmu_src/common/gen_model_description.c $$(call objs,host,$$(filter-out fmu_src/common/fmi2_cs.c,$$($(1)_ALLSRC))) -lm

build/$(1)/fmu/modelDescription.xml: build/$(1)/gen_model_description
	@mkdir -p build/$(1)/fmu/documentation build/$(1)/fmu/sources build/$(1)/fmu/binaries/linux64
	$$< $$@ build/$(1)/guid.h build/$(1)/fmu/documentation/index.html $$(notdir $$($(1)_ALLSRC))

build/$(1)/fmu/binaries/linux64/$(1).so: build/$(1)/fmu/modelDescription.xml fmu_src/common/exports.map $$(call objs_of,linux64,$$($(1)_ALLSRC))
	$$(CC) $$(CFLAGS_FMU) $$(INCLUDES) -Ifmu_src/$(1) -Ibuild/$(1) -shared -o $$@ $$(call objs,linux64,$$($(1)_ALLSRC)) \
	  -Wl,--version-script=fmu_src/common/exports.map -lm

build/$(1)/fmu/binaries/win64/$(1).dll: build/$(1)/fmu/modelDescription.xml $$(call objs_of,win64,$$($(1)_ALLSRC))
	@mkdir -p $$(@D)
	$(WIN64_CC) $(CFLAGS_WIN64) $$(INCLUDES) -Ifmu_src/$(1) -Ibuild/$(1) -shared -static-libgcc -s -Wl,--no-insert-timestamp -o $$@ \
	  $$(call objs,win64,$$($(1)_ALLSRC)) -lm

fmus/$(1).fmu: build/$(1)/fmu/binaries/linux64/$(1).so $(if $(WIN64_FOUND),build/$(1)/fmu/binaries/win64/$(1).dll)
	rm -rf build/$(1)/fmu/sources && mkdir -p build/$(1)/fmu/sources fmus
	cp $$($(1)_ALLSRC) $$(COMMON_HDR) $$(ROBOT_HDR) $$($(1)_HDR) build/$(1)/guid.h build/$(1)/fmu/sources/
	$(if $(WIN64_FOUND),,rm -rf build/$(1)/fmu/binaries/win64; echo "note: $(WIN64_CC) not found, $(1).fmu has no binaries/win64 (apt-get install gcc-mingw-w64-x86-64)")
	$(PY) -m ejcosim.system.fmu_sources note build/$(1)/fmu --cflags "$(CFLAGS_CODE)" --win64-cflags "$(CFLAGS_WIN64_CODE)"
	$(PY) -m ejcosim.formats.fmu_pack build/$(1)/fmu $$@
endef
$(foreach m,$(MODELS),$(eval $(call MODEL_RULES,$(m))))

# FMI 3.0 Co-Simulation variants from the same model code and variable tables: the generator's
# --fmi3 mode (modelDescription.xml, guid.h with the instantiation token, sources/buildDescription.xml),
# fmu_src/common/fmi3_cs.c instead of fmi2_cs.c, FMI 3.0 platform folders x86_64-linux / x86_64-windows.
COMMON3_SRC := fmu_src/common/fmi3_cs.c fmu_src/common/fmu_common.c
define MODEL3_RULES
$(1)_ALLSRC3 := $$(COMMON3_SRC) $$(ROBOT_SRC) $$($(1)_SRC)
B3_$(1) := build/fmi3/$(1)

$$(B3_$(1))/fmu/modelDescription.xml: build/$(1)/gen_model_description
	@mkdir -p $$(B3_$(1))/fmu/documentation $$(B3_$(1))/fmu/sources $$(B3_$(1))/fmu/binaries/x86_64-linux
	$$< --fmi3 $$@ $$(B3_$(1))/guid.h $$(B3_$(1))/fmu/documentation/index.html \
	  $$(B3_$(1))/buildDescription.xml "$(CFLAGS_CODE)" $$(notdir $$($(1)_ALLSRC3))

$$(B3_$(1))/fmu/binaries/x86_64-linux/$(1).so: $$(B3_$(1))/fmu/modelDescription.xml fmu_src/common/exports3.map $$($(1)_DEPS) fmu_src/common/fmi3_cs.c $$(call objs_of,linux64,$$($(1)_ALLSRC3))
	$$(CC) $$(CFLAGS_FMU) $$(INCLUDES) -Ifmu_src/$(1) -I$$(B3_$(1)) -shared -o $$@ $$(call objs,linux64,$$($(1)_ALLSRC3)) \
	  -Wl,--version-script=fmu_src/common/exports3.map -lm

$$(B3_$(1))/fmu/binaries/x86_64-windows/$(1).dll: $$(B3_$(1))/fmu/modelDescription.xml $$($(1)_DEPS) fmu_src/common/fmi3_cs.c $$(call objs_of,win64,$$($(1)_ALLSRC3))
	@mkdir -p $$(@D)
	$(WIN64_CC) $(CFLAGS_WIN64) $$(INCLUDES) -Ifmu_src/$(1) -I$$(B3_$(1)) -shared -static-libgcc -s -Wl,--no-insert-timestamp -o $$@ \
	  $$(call objs,win64,$$($(1)_ALLSRC3)) -lm

fmus/fmi3/$(1).fmu: $$(B3_$(1))/fmu/binaries/x86_64-linux/$(1).so $(if $(WIN64_FOUND),$$(B3_$(1))/fmu/binaries/x86_64-windows/$(1).dll)
	rm -rf $$(B3_$(1))/fmu/sources && mkdir -p $$(B3_$(1))/fmu/sources fmus/fmi3
	cp $$($(1)_ALLSRC3) $$(COMMON_HDR) $$(ROBOT_HDR) $$($(1)_HDR) $$(B3_$(1))/guid.h $$(B3_$(1))/buildDescription.xml \
	  $$(B3_$(1))/fmu/sources/
	$(if $(WIN64_FOUND),,rm -rf $$(B3_$(1))/fmu/binaries/x86_64-windows)
	$(PY) -m ejcosim.system.fmu_sources note $$(B3_$(1))/fmu --cflags "$(CFLAGS_CODE)" --win64-cflags "$(CFLAGS_WIN64_CODE)"
	$(PY) -m ejcosim.formats.fmu_pack $$(B3_$(1))/fmu $$@
endef
$(foreach m,$(MODELS),$(eval $(call MODEL3_RULES,$(m))))

# The fuzz harnesses on the FMI 3.0 entry points (tests/c/fuzz_fmi3.h adapts their FMI 2.0 calls).
define FUZZ3_RULES
build/fuzz/fuzz3_$(1): tests/c/fuzz_fmu.c tests/c/fuzz_common.h tests/c/fuzz_fmi3.h $$(B3_$(1))/fmu/modelDescription.xml $$($(1)_DEPS) fmu_src/common/fmi3_cs.c $$($(1)_FOBJ_gcc)
	@mkdir -p $$(@D)
	$(FUZZ_CC) $(FUZZ_FLAGS) -DFUZZ_FMI3 -fsanitize=$(SANITIZERS) $$(INCLUDES) -Ifmu_src/$(1) -I$$(B3_$(1)) -o $$@ \
	  tests/c/fuzz_fmu.c fmu_src/common/fmi3_cs.c $$($(1)_FOBJ_gcc) -lm

build/fuzz/libfuzz3_$(1): tests/c/fuzz_deserialize.c tests/c/fuzz_common.h tests/c/fuzz_fmi3.h $$(B3_$(1))/fmu/modelDescription.xml $$($(1)_DEPS) fmu_src/common/fmi3_cs.c $$($(1)_FOBJ_clang)
	@mkdir -p $$(@D)
	$$(if $$(CLANG),,$$(error clang not found: apt-get install clang-14 libclang-rt-14-dev))
	$$(CLANG) $(FUZZ_FLAGS) -DFUZZ_FMI3 -fsanitize=fuzzer,$(SANITIZERS) $$(INCLUDES) -Ifmu_src/$(1) -I$$(B3_$(1)) -o $$@ \
	  tests/c/fuzz_deserialize.c fmu_src/common/fmi3_cs.c $$($(1)_FOBJ_clang) -lm
endef

# Fuzzing (the hostile-input campaign): tests/c/fuzz_fmu.c (seeded call sequences and state mutations) under gcc,
# and tests/c/fuzz_deserialize.c under clang libFuzzer, each linked with one FMU's sources and
# built with the complete sanitizer set; then the Python readers (tests/fuzz_readers.py). The
# test suite runs bounded campaigns (tests/test_fmu_fuzz.py, tests/test_formats_fuzz_readers.py); `make fuzz`
# the long ones.
FUZZ_SEED ?= 2011
FUZZ_SEQUENCES ?= 100000
FUZZ_MUTATIONS ?= 20000
FUZZ_SECONDS ?= 300
# inputs per Python reader (SSD, SSV, archive, CSV log, validate-ssv) of tests/fuzz_readers.py
FUZZ_READER_INPUTS ?= 100000
FUZZ_CC ?= gcc
CLANG ?= $(shell command -v clang-14 || command -v clang)
FUZZ_FLAGS := -std=c99 -g -O2 $(WARN) -fno-sanitize-recover=all -Itests/c
# The complete sanitizer set of the fuzz builds (tests/test_fmu_framework.py's sanitizer test reads
# it from here): GCC's `undefined` leaves out float-cast-overflow (a double outside the range of
# the integer it is converted to) and float-divide-by-zero; the FMUs do not rely on IEEE division
# by zero, so both are errors here (docs/hostile_input.md).
SANITIZERS := address,undefined,float-cast-overflow,float-divide-by-zero
# As for the FMUs, every source but the entry points is compiled once per sanitizer compiler,
# build/fuzz/obj/{gcc,clang}/; the harnesses link them. `make fuzz-objects-gcc|clang` builds the
# objects every harness shares (the test suite does, once, before it builds harnesses in parallel).
fobjs = $(2:fmu_src/%.c=build/fuzz/obj/$(1)/%.o)
FUZZ_OBJ_gcc := $(call fobjs,gcc,$(SHARED_SRC))
FUZZ_OBJ_clang := $(call fobjs,clang,$(SHARED_SRC))
build/fuzz/obj/gcc/%.o: fmu_src/%.c $(ALL_HDR) $(STAMP)
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_FLAGS) -fsanitize=$(SANITIZERS) $(INCLUDES) -Ifmu_src/$(*D) -c -o $@ $<
build/fuzz/obj/clang/%.o: fmu_src/%.c $(ALL_HDR) $(STAMP)
	@mkdir -p $(@D)
	$(if $(CLANG),,$(error clang not found: apt-get install clang-14 libclang-rt-14-dev))
	$(CLANG) $(FUZZ_FLAGS) -fsanitize=fuzzer-no-link,$(SANITIZERS) $(INCLUDES) -Ifmu_src/$(*D) -c -o $@ $<
fuzz-objects-gcc: $(FUZZ_OBJ_gcc)
fuzz-objects-clang: $(FUZZ_OBJ_clang)

define FUZZ_RULES
# the objects a harness of this FMU links, per sanitizer compiler: the shared ones and its own
$(1)_FOBJ_gcc := $$(FUZZ_OBJ_gcc) $$(call fobjs,gcc,$$($(1)_SRC))
$(1)_FOBJ_clang := $$(FUZZ_OBJ_clang) $$(call fobjs,clang,$$($(1)_SRC))
build/fuzz/fuzz_$(1): tests/c/fuzz_fmu.c tests/c/fuzz_common.h build/$(1)/fmu/modelDescription.xml $$($(1)_DEPS) $$($(1)_FOBJ_gcc)
	@mkdir -p $$(@D)
	$(FUZZ_CC) $(FUZZ_FLAGS) -fsanitize=$(SANITIZERS) $$(INCLUDES) -Ifmu_src/$(1) -Ibuild/$(1) -o $$@ \
	  tests/c/fuzz_fmu.c fmu_src/common/fmi2_cs.c $$($(1)_FOBJ_gcc) -lm

build/fuzz/libfuzz_$(1): tests/c/fuzz_deserialize.c tests/c/fuzz_common.h build/$(1)/fmu/modelDescription.xml $$($(1)_DEPS) $$($(1)_FOBJ_clang)
	@mkdir -p $$(@D)
	$$(if $$(CLANG),,$$(error clang not found: apt-get install clang-14 libclang-rt-14-dev))
	$$(CLANG) $(FUZZ_FLAGS) -fsanitize=fuzzer,$(SANITIZERS) $$(INCLUDES) -Ifmu_src/$(1) -Ibuild/$(1) -o $$@ \
	  tests/c/fuzz_deserialize.c fmu_src/common/fmi2_cs.c $$($(1)_FOBJ_clang) -lm

# the generic C driver (tests/c/fmu_driver.c: every FMI call in order, with its expectations)
build/fuzz/driver_$(1): tests/c/fmu_driver.c build/$(1)/fmu/modelDescription.xml $$($(1)_DEPS) $$($(1)_FOBJ_gcc)
	@mkdir -p $$(@D)
	$(FUZZ_CC) $(FUZZ_FLAGS) -fsanitize=$(SANITIZERS) $$(INCLUDES) -Ifmu_src/$(1) -Ibuild/$(1) -o $$@ \
	  tests/c/fmu_driver.c fmu_src/common/fmi2_cs.c $$($(1)_FOBJ_gcc) -lm
endef
$(foreach m,$(MODELS),$(eval $(call FUZZ_RULES,$(m))))
$(foreach m,$(MODELS),$(eval $(call FUZZ3_RULES,$(m))))

# the long campaign on the FMI 3.0 entry points (the FMI 2.0 one: make fuzz)
fuzz3: $(MODELS:%=build/fuzz/fuzz3_%) $(MODELS:%=build/fuzz/libfuzz3_%)
	@set -e; for m in $(MODELS); do build/fuzz/fuzz3_$$m $(FUZZ_SEED) $(FUZZ_SEQUENCES) $(FUZZ_MUTATIONS) 2; done
	@set -e; for m in $(MODELS); do mkdir -p build/fuzz/corpus3_$$m; \
	  build/fuzz/libfuzz3_$$m -seed=$(FUZZ_SEED) -max_total_time=$(FUZZ_SECONDS) -timeout=2 -len_control=0 -artifact_prefix=build/fuzz/ \
	    -max_len=512 -print_final_stats=1 build/fuzz/corpus3_$$m 2>&1 | grep -E "^(Done|stat::number_of_executed_units|==)"; done

fuzz: $(MODELS:%=build/fuzz/fuzz_%) $(MODELS:%=build/fuzz/libfuzz_%)
	@set -e; for m in $(MODELS); do build/fuzz/fuzz_$$m $(FUZZ_SEED) $(FUZZ_SEQUENCES) $(FUZZ_MUTATIONS) 2; done
	@set -e; for m in $(MODELS); do mkdir -p build/fuzz/corpus_$$m; \
	  build/fuzz/libfuzz_$$m -seed=$(FUZZ_SEED) -max_total_time=$(FUZZ_SECONDS) -timeout=2 -len_control=0 -artifact_prefix=build/fuzz/ \
	    -max_len=512 -print_final_stats=1 build/fuzz/corpus_$$m 2>&1 | grep -E "^(Done|stat::number_of_executed_units|==)"; done
	$(PY) tests/fuzz_readers.py --inputs $(FUZZ_READER_INPUTS) --seed $(FUZZ_SEED) build/fuzz/readers
	# the suite's campaigns at their full size (the suite runs them smaller)
	EJCOSIM_FULL_CAMPAIGNS=1 $(PYTEST) tests/test_fmu_fuzz.py tests/test_formats_fuzz_readers.py

main: fmus
	$(PY) -m ejcosim plant-report --out out
	$(PY) -m ejcosim experiments --out out
	$(PY) -m ejcosim identify --out out/identification
	$(PY) -m ejcosim robustness --identified out/identification/TV800_identified.ssv --out out
	# the stability section of summary.md; exit 3 (unstable somewhere) is a result, 1 a failure
	$(PY) -m ejcosim stability --uncertainty out/identification/TV800_identified.ssv --bands --certificate \
	  --design out/stability/TV800_robust_TVFB.ssv --compare --out out/stability --summary out/summary.md \
	  || [ $$? -eq 3 ]

# The suite in pytest-xdist worker processes, one per core (TEST_WORKERS=0: in this process): the
# tests of a module that share a module-scoped fixture in one worker, the longest first, in the
# order tests/conftest.py gives them (pytest_collection_modifyitems).
TEST_WORKERS ?= auto
PYTEST := $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder

test: fmus lint
	$(PYTEST) tests

test-fast: fmus lint
	$(PYTEST) -m "not slow" tests

bench: fmus ssp
	$(PY) -m ejcosim.bench.main
	$(PY) -m ejcosim.bench.engines
	$(PY) -m ejcosim.sweep.bench --repeat 3

# the sdist and the platform wheel in dist/ (PEP 517, setuptools: setup.py runs `make fmus` with the
# build environment's Python and puts the FMUs, the SSP sources and the paper's tables in the wheel)
dist: $(STAMP)
	rm -rf dist && $(PY) -m build --outdir dist .

# one .ssp per experiment from ssp/*.ssd and ssp/parameters/*.ssv, schema- and FMU-checked
# (regenerate the sources from the FMUs with: python -m ejcosim.system.archives generate)
ssp: fmus
	$(PY) -m ejcosim.system.archives pack --out ssp
	mkdir -p ssp/fmi3 && $(PY) -m ejcosim.system.archives pack --fmu-dir fmus/fmi3 --out ssp/fmi3

generate: $(STAMP)
	$(PY) -m ejcosim.model.codegen
	$(PY) -m ejcosim.model.nominal_header
	$(PY) -m ejcosim.constants

lint: $(STAMP)
	$(VENV)/bin/ruff check python tests

clean:
	rm -rf build fmus out ssp/*.ssp ssp/fmi3 dist
