# examples-c/Makefile: build libtsubu_ffi.a with cargo, then every examples-c/*.c against it.
#
#   make                        the library (cargo, release profile) and the examples
#   make run                    ... and run each example (from this directory)
#   make tsubu.pc PREFIX=/usr/local
#                               fill ../ffi/tsubu.pc.in for an install prefix
#   make install PREFIX=/usr/local [DESTDIR=...]
#                               install tsubu.h, libtsubu_ffi.a, libtsubu_ffi.so and tsubu.pc
#   make clean
#
# Variables: CC (default gcc), CFLAGS, CARGO, PROFILE (cargo profile: release, dev, ...),
# TARGET_DIR (cargo's target directory), PREFIX, DESTDIR, PC_FILE (where tsubu.pc is written).

ROOT       := ..
CARGO      ?= cargo
ifeq ($(origin CC),default)
CC         := gcc
endif
CFLAGS     ?= -std=c11 -Wall -Wextra -Wpedantic -Werror -O2
LDLIBS     := -lpthread -ldl -lm
PROFILE    ?= release
TARGET_DIR ?= $(ROOT)/target
BUILD_DIR  := $(TARGET_DIR)/$(if $(filter dev test,$(PROFILE)),debug,$(PROFILE))
LIB        := $(BUILD_DIR)/libtsubu_ffi.a
HEADER     := $(ROOT)/include/tsubu.h
PREFIX     ?= /usr/local
PC_FILE    ?= tsubu.pc
VERSION    := $(shell sed -n 's/^\#define TSUBU_VERSION_STRING "\(.*\)"/\1/p' $(HEADER))
EXAMPLES   := $(basename $(wildcard *.c))

.PHONY: all run install clean FORCE

all: $(EXAMPLES)

# cargo decides whether the library is stale; make relinks only when the archive changed.
$(LIB): FORCE
	$(CARGO) build --manifest-path $(ROOT)/Cargo.toml -p tsubu-ffi --profile $(PROFILE) \
		--target-dir $(TARGET_DIR)

%: %.c $(LIB) $(HEADER)
	$(CC) $(CFLAGS) -I$(ROOT)/include $< $(LIB) $(LDLIBS) -o $@

run: all
	@set -e; for e in $(EXAMPLES); do echo "== $$e"; ./$$e; done

$(PC_FILE): $(ROOT)/ffi/tsubu.pc.in FORCE
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|$(VERSION)|g' $< > $@

install: $(LIB) $(PC_FILE)
	install -d $(DESTDIR)$(PREFIX)/include $(DESTDIR)$(PREFIX)/lib/pkgconfig
	install -m 644 $(HEADER) $(DESTDIR)$(PREFIX)/include/tsubu.h
	install -m 644 $(LIB) $(DESTDIR)$(PREFIX)/lib/libtsubu_ffi.a
	install -m 755 $(BUILD_DIR)/libtsubu_ffi.so $(DESTDIR)$(PREFIX)/lib/libtsubu_ffi.so
	install -m 644 $(PC_FILE) $(DESTDIR)$(PREFIX)/lib/pkgconfig/tsubu.pc

clean:
	rm -f $(EXAMPLES) tsubu.pc
