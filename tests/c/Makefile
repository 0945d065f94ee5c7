# SPDX-License-Identifier: GPL-3.0-or-later
# marey's C unit tests: every tests/c/test_*.c is one program, built under ASan + UBSan into bin/.
#
#   make -C tests/c            build all tests
#   make -C tests/c check      build and run all; fails on any failure
#   make -C tests/c valgrind   build without sanitizers (bin/vg/) and run all under valgrind
#
# Every test and benchmark links every core source (csrc/*.c; the binding, csrc/py/, is not
# there), so a new test or a new core file builds at once.
CC ?= cc
ROOT := ../..
CSRC := $(ROOT)/csrc
BIN := bin
CFLAGS_COMMON := -std=c11 -Wall -Wextra -Werror -g -O1 -ffp-contract=off -I$(CSRC)
SANITIZE := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
LDLIBS := -lm


CORE_ALL := $(filter-out $(CSRC)/module.c,$(wildcard $(CSRC)/*.c))
CORE_H := $(wildcard $(CSRC)/*.h)
# Each core source is compiled once per flavour (sanitized, plain for valgrind) and every test
# links the objects: compiling all of csrc/ again for each test program made the C layer
# compile-bound (minutes under ASan).
CORE_OBJS := $(patsubst $(CSRC)/%.c,$(BIN)/obj/%.o,$(CORE_ALL))
VG_OBJS := $(patsubst $(CSRC)/%.c,$(BIN)/vg/obj/%.o,$(CORE_ALL))

TESTS := $(patsubst %.c,%,$(wildcard test_*.c))
PROGS := $(addprefix $(BIN)/,$(TESTS))
VGPROGS := $(addprefix $(BIN)/vg/,$(TESTS))

.PHONY: all check valgrind clean
all: $(PROGS)

.SECONDEXPANSION:
$(BIN)/obj/%.o: $(CSRC)/%.c $(CORE_H) | $(BIN)/obj
	$(CC) $(CFLAGS_COMMON) $(SANITIZE) -c -o $@ $<

$(BIN)/vg/obj/%.o: $(CSRC)/%.c $(CORE_H) | $(BIN)/vg/obj
	$(CC) $(CFLAGS_COMMON) -c -o $@ $<

$(BIN)/%: %.c check.h $(CORE_OBJS) $(CORE_H) | $(BIN)
	$(CC) $(CFLAGS_COMMON) $(SANITIZE) -o $@ $< $(CORE_OBJS) $(LDLIBS)

$(BIN)/vg/%: %.c check.h $(VG_OBJS) $(CORE_H) | $(BIN)/vg
	$(CC) $(CFLAGS_COMMON) -o $@ $< $(VG_OBJS) $(LDLIBS)

$(BIN) $(BIN)/vg $(BIN)/obj $(BIN)/vg/obj:
	mkdir -p $@

# Runs every test even after a failure, then fails if any did.
check: $(PROGS)
	@fail=0; for t in $(PROGS); do echo "== $$t"; ./$$t || fail=1; done; exit $$fail

valgrind: $(VGPROGS)
	@fail=0; for t in $(VGPROGS); do echo "== valgrind $$t"; \
	  valgrind -q --error-exitcode=99 --leak-check=full ./$$t || fail=1; done; exit $$fail

clean:
	rm -rf $(BIN)

# --- FK (skeleton core): its test's sources, and the FK/Jacobian benchmark (-O2, no sanitizers,
# the flags setup.py builds the module with). `bench` is a double-colon rule so other areas can
# add their own benchmarks to it.
BENCH_CFLAGS := -std=c11 -O2 -Wall -Wextra -Werror -ffp-contract=off -I$(CSRC) -I$(ROOT)/tests/bench

.PHONY: bench
bench:: $(BIN)/bench/bench_fk
	./$(BIN)/bench/bench_fk

$(BIN)/bench/bench_fk: $(ROOT)/tests/bench/bench_fk.c $(ROOT)/tests/bench/iiwa.h $(CORE_ALL) $(CORE_H)
	mkdir -p $(@D)
	$(CC) $(BENCH_CFLAGS) -o $@ $< $(CORE_ALL) $(LDLIBS)

# The test-only helpers a concept's programs share (one header per concept, no copies).
SKELETON_TESTS := test_skeleton test_fk test_jacobian test_basis
IK_TESTS := test_ik test_ik_limits test_ik_goals test_ik_pole test_ik_stretch test_ik_restarts test_ik_analytic
ROTATION_TESTS := test_rotation test_euler test_slerp
$(foreach t,$(SKELETON_TESTS),$(BIN)/$(t) $(BIN)/vg/$(t)): skeleton_oracle.h skeleton_blender_cases.h
$(foreach t,$(IK_TESTS),$(BIN)/$(t) $(BIN)/vg/$(t)): ik_oracle.h
$(foreach t,$(ROTATION_TESTS),$(BIN)/$(t) $(BIN)/vg/$(t)): rotation_oracle.h

# --- SOLVE (IK solvers and linear algebra): test sources and the IK benchmark (-O2, no sanitizers).
$(BIN)/test_ik $(BIN)/vg/test_ik: ik_fixtures.h
$(BIN)/test_ik_twobone $(BIN)/vg/test_ik_twobone $(BIN)/test_ik_analytic $(BIN)/vg/test_ik_analytic: twobone_fixtures.h

# The two-bone closed form against pinv (tests/bench/bench_twobone.c): `make bench_twobone`.
.PHONY: bench_twobone
bench_twobone: $(BIN)/bench/bench_twobone
	./$(BIN)/bench/bench_twobone

bench:: bench_twobone

$(BIN)/bench/bench_twobone: $(ROOT)/tests/bench/bench_twobone.c twobone_fixtures.h $(CORE_ALL) $(CORE_H)
	mkdir -p $(@D)
	$(CC) $(BENCH_CFLAGS) -o $@ $< $(CORE_ALL) $(LDLIBS)

bench:: $(BIN)/bench/bench_ik_core
	./$(BIN)/bench/bench_ik_core

$(BIN)/bench/bench_ik_core: $(ROOT)/tests/bench/bench_ik_core.c $(ROOT)/tests/bench/iiwa.h ik_fixtures.h $(CORE_ALL) $(CORE_H)
	mkdir -p $(@D)
	$(CC) $(BENCH_CFLAGS) -o $@ $< $(CORE_ALL) $(LDLIBS)
