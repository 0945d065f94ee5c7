# SPDX-License-Identifier: GPL-3.0-or-later
# marey's C unit tests: every tests/c/test_*.c is one program, built under ASan + UBSan into bin/.
#
#   make -C tests/c            build all tests
#   make -C tests/c check      build and run all; fails on any failure
#   make -C tests/c valgrind   build without sanitizers (bin/vg/) and run all under valgrind
#
# Each test lists the core sources it needs in a variable SRC_<name>; add a test by adding
# SRC_test_foo = ... below (test_foo.c itself is implied).
CC ?= cc
ROOT := ../..
CSRC := $(ROOT)/csrc
BIN := bin
CFLAGS_COMMON := -std=c11 -Wall -Wextra -Werror -g -O1 -ffp-contract=off -I$(CSRC)
SANITIZE := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
LDLIBS := -lm

SRC_test_rotation := $(CSRC)/status.c $(CSRC)/rotation.c
SRC_test_interp := $(CSRC)/status.c $(CSRC)/rotation.c $(CSRC)/interp.c

TESTS := $(patsubst %.c,%,$(wildcard test_*.c))
PROGS := $(addprefix $(BIN)/,$(TESTS))
VGPROGS := $(addprefix $(BIN)/vg/,$(TESTS))

.PHONY: all check valgrind clean
all: $(PROGS)

.SECONDEXPANSION:
$(BIN)/%: %.c check.h $$(SRC_$$*) $(wildcard $(CSRC)/*.h) | $(BIN)
	$(CC) $(CFLAGS_COMMON) $(SANITIZE) -o $@ $< $(SRC_$*) $(LDLIBS)

$(BIN)/vg/%: %.c check.h $$(SRC_$$*) $(wildcard $(CSRC)/*.h) | $(BIN)/vg
	$(CC) $(CFLAGS_COMMON) -o $@ $< $(SRC_$*) $(LDLIBS)

$(BIN) $(BIN)/vg:
	mkdir -p $@

# Runs every test even after a failure, then fails if any did.
check: $(PROGS)
	@fail=0; for t in $(PROGS); do echo "== $$t"; ./$$t || fail=1; done; exit $$fail

valgrind: $(VGPROGS)
	@fail=0; for t in $(VGPROGS); do echo "== valgrind $$t"; \
	  valgrind -q --error-exitcode=99 --leak-check=full ./$$t || fail=1; done; exit $$fail

clean:
	rm -rf $(BIN)
