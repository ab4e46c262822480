# Makefile - the whole build of impactd, in one non-recursive file.
#
#   make            build/impactd and build/impactctl
#   make deps       install the Debian packages the build needs (apt-get, as root)
#   make demo       replay a generated fixture through the whole pipeline
#   make test       unit + end-to-end tests, then the same tests under ASan/UBSan,
#                   then the threaded ones under TSan (each in its own tree)
#   make bench      replay speed and memory against a bare libsndfile decode
#   make qcmap      the detection map of second impacts, into docs/qc-map.md
#   make install    binaries, man pages, example configuration (DESTDIR, PREFIX)
#   make fuzz       libFuzzer on the control protocol parser, the replay path and
#                   the HTTP path (fuzz-ctl, fuzz-replay, fuzz-web), FUZZ_SECONDS (60) each
#
# User knobs (CFLAGS, CPPFLAGS, LDFLAGS) are appended last, so `make CFLAGS=-O0`
# never drops the warnings or the pkg-config flags.

PREFIX     ?= /usr/local
BINDIR     ?= $(PREFIX)/bin
SBINDIR    ?= $(PREFIX)/sbin
MANDIR     ?= $(PREFIX)/share/man
DOCDIR     ?= $(PREFIX)/share/doc/impactd
# the page's files: the daemon finds them from its own path, SBINDIR/../share
WWWDIR      = $(PREFIX)/share/impactd/www
# the parts loaded when used (mod.h): found the same way, SBINDIR/../lib/impactd
MODDIR      = $(PREFIX)/lib/impactd
SYSCONFDIR ?= /etc
UNITDIR    ?= $(PREFIX)/lib/systemd/system
SYSUSERSDIR ?= $(PREFIX)/lib/sysusers.d
UDEVRULESDIR ?= $(PREFIX)/lib/udev/rules.d
PKG_CONFIG ?= pkg-config
WITH_IIO   ?= 1
# the workshop's central store (PostgreSQL, libpq): 0 builds without it
WITH_PQ    ?= 1
B          ?= build
VERSION     = 0.1.0

CFLAGS ?= -O3 -g

# One object tree per sanitizer configuration: build-address-undefined,
# build-thread, ... (never an ASan object in a TSan link).
comma := ,
BASE  := $(B)
ifneq ($(SANITIZE),)
override B := $(B)-$(subst $(comma),-,$(SANITIZE))
SAN_FLAGS  = -fsanitize=$(SANITIZE) -fno-omit-frame-pointer -fno-sanitize-recover=all
endif

# Debian packages: build dependencies, the tools the tests call, and clang
# for `make fuzz`. Only `make deps` installs them. libopenblas0-serial puts
# OpenBLAS behind LAPACK's libblas/liblapack (single-threaded, so a run's
# results do not depend on threads): the modal fit takes half the time of
# the reference BLAS's.
DEB_PKGS = build-essential pkg-config libfftw3-dev libsndfile1-dev libsqlite3-dev \
           libinih-dev nettle-dev libplplot-dev plplot-driver-cairo fonts-dejavu-core \
           libcmocka-dev zlib1g-dev libxml2-dev libsystemd-dev sqlite3 python3 groff-base man-db systemd \
           clang liblapacke-dev libopenblas0-serial libflac-dev libmicrohttpd-dev chromium \
           $(if $(filter 1,$(WITH_IIO)),libiio-dev) $(if $(filter 1,$(WITH_PQ)),libpq-dev postgresql-15)

PKGS = fftw3 sndfile sqlite3 inih nettle plplot libsystemd lapacke flac libmicrohttpd $(if $(filter 1,$(WITH_IIO)),libiio) \
       $(if $(filter 1,$(WITH_PQ)),libpq)
# What the programs link; libiio and libmicrohttpd are the parts' (below).
LINK_PKGS = $(filter-out libiio libmicrohttpd,$(PKGS))

# Recursively expanded on purpose: pkg-config runs when a recipe needs the
# flags, which is after `deps` has had the chance to install the packages.
ALL_CPPFLAGS = -Iinclude -D_GNU_SOURCE -DWITH_IIO=$(WITH_IIO) -DWITH_PQ=$(WITH_PQ) -MMD -MP $(CPPFLAGS)
ALL_CFLAGS   = -std=c11 -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes \
               -Wmissing-prototypes -pthread \
               $(shell $(PKG_CONFIG) --cflags $(PKGS)) $(SAN_FLAGS) $(CFLAGS)
ALL_LDFLAGS  = -pthread -Wl,--as-needed $(SAN_FLAGS) $(LDFLAGS)
ALL_LDLIBS   = $(shell $(PKG_CONFIG) --libs $(LINK_PKGS)) -lfftw3_threads -lm $(LDLIBS)
TEST_LDLIBS  = $(shell $(PKG_CONFIG) --libs cmocka zlib libxml-2.0)

# What links where. The daemon side (acquisition, sessions, socket, drivers)
# is impactd's; the query, model and plot side is impactctl's; both share
# the configuration, the analysis and the store. Tests and tools get all.
MAINS      = src/impactd.c src/impactctl.c
MOD_SRC    = drivers/drv_iio.c src/webhttp.c
DAEMON_SRC = $(filter-out $(MOD_SRC),$(wildcard src/run.c src/run_view.c src/run_acq.c src/daemon.c src/daemon_ctl.c src/monitor.c src/persist.c src/ctlsock.c \
               src/ring.c src/rec.c src/detect.c src/hash.c src/batch.c src/web.c src/syncer.c) $(wildcard drivers/*.c))
CTL_SRC    = $(wildcard src/cli*.c src/ctlclient.c src/plot.c src/plot_model.c src/export.c src/outfile.c src/history.c src/check.c \
               src/pgstore.c src/pgstore_copy.c \
               src/model.c src/match.c src/reprocess.c)
COMMON_SRC = $(filter-out $(MAINS) $(DAEMON_SRC) $(CTL_SRC) $(MOD_SRC),$(wildcard src/*.c))
objs       = $(patsubst %.c,$(B)/%.o,$(1))
COMMON     = $(call objs,$(COMMON_SRC)) $(B)/gen/version.o
ALL_OBJ    = $(COMMON) $(call objs,$(DAEMON_SRC) $(CTL_SRC))
TESTS      = $(patsubst tests/%.c,$(B)/tests/%,$(wildcard tests/test_*.c))
TOOLS      = $(B)/tools/genfix $(B)/tools/bench_decode $(B)/tools/bench $(B)/tools/qcmap

# The parts loaded when used (mod.h): the live driver and the page's server,
# each a shared object with its library, so a replay or a query never maps
# libiio, libmicrohttpd and what they pull in (about 5 MiB resident). A part
# binds to the few calls of the program it is loaded into: MOD_IMPORTS, the
# only symbols a program exports (a missing one fails the load, RTLD_NOW).
MODS        = $(B)/lib/impactd/iio.so $(B)/lib/impactd/web.so
MOD_IMPORTS = log_debug log_info log_warn log_err thread_start cfg_channel_units_per_volt ctl_parse json_str
EXPORT_FLAGS = $(foreach s,$(MOD_IMPORTS),-Wl,--export-dynamic-symbol=$(s))
all: $(B)/impactd $(B)/impactctl $(MODS)

$(B)/pic/%.o: %.c | $(B)/.deps-ok
	@mkdir -p $(@D)
	$(CC) $(ALL_CPPFLAGS) $(ALL_CFLAGS) -fPIC -c -o $@ $<
$(B)/lib/impactd/iio.so: $(B)/pic/drivers/drv_iio.o
	@mkdir -p $(@D)
	$(CC) $(ALL_LDFLAGS) -shared -o $@ $^ $(if $(filter 1,$(WITH_IIO)),$(shell $(PKG_CONFIG) --libs libiio))
$(B)/lib/impactd/web.so: $(B)/pic/src/webhttp.o
	@mkdir -p $(@D)
	$(CC) $(ALL_LDFLAGS) -shared -o $@ $^ $(shell $(PKG_CONFIG) --libs libmicrohttpd)

$(B)/impactd: $(B)/src/impactd.o $(COMMON) $(call objs,$(DAEMON_SRC))
	$(CC) $(ALL_LDFLAGS) $(EXPORT_FLAGS) -o $@ $^ $(ALL_LDLIBS)
$(B)/impactctl: $(B)/src/impactctl.o $(COMMON) $(call objs,$(CTL_SRC))
	$(CC) $(ALL_LDFLAGS) -o $@ $^ $(ALL_LDLIBS)

$(B)/tests/test_%: $(B)/tests/test_%.o $(B)/tests/harness.o $(B)/tools/pgserver.o $(ALL_OBJ) | $(MODS)
	$(CC) $(ALL_LDFLAGS) $(EXPORT_FLAGS) -o $@ $^ $(ALL_LDLIBS) $(TEST_LDLIBS)
$(B)/tools/%: $(B)/tools/%.o $(ALL_OBJ) | $(MODS)
	$(CC) $(ALL_LDFLAGS) $(EXPORT_FLAGS) -o $@ $^ $(ALL_LDLIBS)
$(B)/tools/genfix $(B)/tools/qcmap $(B)/tests/test_qc $(B)/tests/test_fit: $(B)/tools/synth.o
$(B)/tools/bench: $(B)/tools/bench_fit.o $(B)/tools/bench_page.o $(B)/tools/bench_replay.o $(B)/tools/bench_util.o \
		   $(B)/tools/synth.o $(B)/tools/bench_central.o $(B)/tools/pgserver.o
$(B)/tools/%.o $(B)/tests/test_qc.o $(B)/tests/test_fit.o $(B)/tests/harness.o: ALL_CPPFLAGS += -Itools

$(B)/tests/%.o: ALL_CPPFLAGS += -DFIXTURE_DIR=\"$(CURDIR)/fixtures\" \
	-DGEN_DIR=\"$(CURDIR)/$(B)/fixtures\" -DBUILD_DIR=\"$(CURDIR)/$(B)\" \
	-DSHARED_DIR=\"$(CURDIR)/../shared\" -DSRC_DIR=\"$(CURDIR)\"
$(B)/tests/%.o: ALL_CFLAGS += $(shell $(PKG_CONFIG) --cflags cmocka zlib libxml-2.0)

$(B)/%.o: %.c | $(B)/.deps-ok
	@mkdir -p $(@D)
	$(CC) $(ALL_CPPFLAGS) $(ALL_CFLAGS) -c -o $@ $<
$(B)/gen/version.o: $(B)/gen/version.c | $(B)/.deps-ok
	$(CC) $(ALL_CPPFLAGS) $(ALL_CFLAGS) -c -o $@ $<

# The revision every binary and every stored run names: rewritten (and so
# recompiled and relinked) only when `git describe` says something new.
$(B)/gen/version.c: FORCE
	@mkdir -p $(@D)
	@rev=$$(git describe --always --dirty 2>/dev/null || echo unknown); \
	printf '/* generated by the Makefile: do not edit */\n#include "version.h"\n%s\n%s\n' \
	    "const char version_number[] = \"$(VERSION)\";" \
	    "const char version_rev[] = \"$$rev\";" > $@.tmp; \
	if cmp -s $@.tmp $@; then rm -f $@.tmp; else mv $@.tmp $@; fi
FORCE:

# --- Debian packages -------------------------------------------------------
# A build tree checks once that the packages are there, and says what to
# run when they are not; `make deps` (as root) is the one place that
# installs them.
missing_pkgs = for p in $(DEB_PKGS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'ok installed' || echo $$p; done
$(B)/.deps-ok: Makefile
	@missing=$$($(missing_pkgs)); \
	if [ -n "$$missing" ]; then \
	  echo "deps: missing Debian packages:" $$missing >&2; \
	  echo "deps: run 'make deps' as root (it runs apt-get install)" >&2; exit 1; \
	fi
	@mkdir -p $(@D) && touch $@
deps:
	@missing=$$($(missing_pkgs)); \
	if [ -z "$$missing" ]; then echo "deps: every Debian package is installed"; \
	elif [ "$$(id -u)" != 0 ]; then \
	  echo "deps: run as root to install:" $$missing >&2; exit 1; \
	else echo "deps: installing" $$missing; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi

# --- fixtures, demo, tests, bench -----------------------------------------
# Fixtures are generated from known modal parameters (tools/genfix.c and
# fixtures/*.fix); they are rebuilt whenever the generator or a spec changes.
FIX_SPECS = $(wildcard fixtures/*.fix)
$(B)/fixtures/.stamp: $(B)/tools/genfix $(FIX_SPECS)
	@mkdir -p $(@D)
	$(B)/tools/genfix -o $(B)/fixtures $(FIX_SPECS)
	@touch $@
fixtures: $(B)/fixtures/.stamp

demo: all $(B)/fixtures/.stamp
	@rm -f $(B)/demo.db
	$(B)/impactd --replay $(B)/fixtures/wheel_2acc_51k2.flac \
	    --config fixtures/wheel_2acc_51k2.conf --db $(B)/demo.db --wheel W-DEMO
	@echo
	$(B)/impactctl --db $(B)/demo.db runs
	$(B)/impactctl --db $(B)/demo.db plot 1 --channel radial -o $(B)/demo.png
	@echo "demo: the radial spectrum is plotted in $(B)/demo.png"

demo-web: all $(B)/fixtures/.stamp
	sh tools/demo-web.sh $(B)

check: all $(TESTS) $(B)/tools/qcmap $(B)/fixtures/.stamp
	@LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp:print_suppressions=0 \
	TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" \
	sh tests/run-tests.sh "check $(B)" $(if $(CHECK),$(addprefix $(B)/tests/,$(CHECK)),$(TESTS))

# The threaded parts again under ThreadSanitizer, in their own tree.
TSAN_TESTS = test_ring test_keep test_level test_batch test_web test_runstop test_iio test_daemon test_session test_live test_ctlsock test_pg

test: check
	@$(MAKE) --no-print-directory SANITIZE=address,undefined check
	@$(MAKE) --no-print-directory SANITIZE=thread CHECK="$(TSAN_TESTS)" check

# The detection map of second impacts without a force channel: a synthetic
# grid of rebounds and clean hits, measured and written to docs/qc-map.md.
qcmap: $(B)/tools/qcmap
	$(B)/tools/qcmap -o docs/qc-map.md > /dev/null
	@grep -A8 '^## Summary' docs/qc-map.md

bench: all $(TOOLS) $(B)/fixtures/.stamp
	$(B)/tools/bench $(B)

# libFuzzer (clang, from make deps): the control protocol's parser, the
# whole replay path over mutated recordings, and the HTTP request path (the
# server of web.h in process, one connection per input). Seeds in
# tests/ctl-seeds, tests/web-seeds and small WAVs made here; what the
# fuzzers find accumulates in $(B)/fuzz.
FUZZ_SECONDS ?= 60
FUZZ_CC      ?= clang
FUZZ_FLAGS    = -Iinclude -D_GNU_SOURCE -DWITH_IIO=$(WITH_IIO) -DWITH_PQ=$(WITH_PQ) -std=c11 -g -O1 \
                -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
$(B)/fuzz/fuzz_ctl: tools/fuzz_ctl.c src/ctlproto.c src/text.c include/ctlproto.h | $(B)/.deps-ok
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_FLAGS) -Wall -Wextra -Werror -o $@ tools/fuzz_ctl.c src/ctlproto.c src/text.c -lm
$(B)/fuzz/fuzz_replay: tools/fuzz_replay.c $(COMMON_SRC) $(DAEMON_SRC) $(B)/gen/version.c | $(B)/.deps-ok
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(shell $(PKG_CONFIG) --cflags $(PKGS)) -o $@ $^ $(ALL_LDLIBS)
$(B)/fuzz/fuzz_web: tools/fuzz_web.c src/webhttp.c src/log.c src/text.c src/ctlproto.c src/json.c | $(B)/.deps-ok
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_FLAGS) -Wall -Wextra -Werror $(shell $(PKG_CONFIG) --cflags libmicrohttpd) \
	    -o $@ $^ $(shell $(PKG_CONFIG) --libs libmicrohttpd) -lpthread
$(B)/fuzz/replay-seeds/.stamp: tests/replay-seeds.py
	@mkdir -p $(@D)
	python3 tests/replay-seeds.py $(@D)
	@touch $@
fuzz-ctl: $(B)/fuzz/fuzz_ctl
	@mkdir -p $(B)/fuzz/corpus
	$(B)/fuzz/fuzz_ctl -max_total_time=$(FUZZ_SECONDS) -max_len=4200 -print_final_stats=1 \
	    $(B)/fuzz/corpus tests/ctl-seeds
fuzz-replay: $(B)/fuzz/fuzz_replay $(B)/fuzz/replay-seeds/.stamp
	@mkdir -p $(B)/fuzz/replay-corpus
	$(B)/fuzz/fuzz_replay -max_total_time=$(FUZZ_SECONDS) -max_len=65536 -timeout=10 \
	    -print_final_stats=1 $(B)/fuzz/replay-corpus $(B)/fuzz/replay-seeds
fuzz-web: $(B)/fuzz/fuzz_web
	@mkdir -p $(B)/fuzz/web-corpus
	$(B)/fuzz/fuzz_web -max_total_time=$(FUZZ_SECONDS) -max_len=40000 -timeout=20 \
	    -print_final_stats=1 $(B)/fuzz/web-corpus tests/web-seeds
fuzz: fuzz-ctl fuzz-replay fuzz-web

# --- install --------------------------------------------------------------
# DESTDIR stages the tree for a package; nothing outside it is touched.
# The configuration in SYSCONFDIR is the administrator's: installed only
# when absent, and left by uninstall.
INSTALLED = $(SBINDIR)/impactd $(BINDIR)/impactctl $(MANDIR)/man8/impactd.8 \
            $(MANDIR)/man1/impactctl.1 $(DOCDIR)/impactd.conf $(DOCDIR)/schema.md \
            $(UNITDIR)/impactd.service $(SYSUSERSDIR)/impactd.conf \
            $(UDEVRULESDIR)/60-impactd-iio.rules $(addprefix $(WWWDIR)/,$(notdir $(WWW_FILES))) \
            $(addprefix $(MODDIR)/,$(notdir $(MODS)))
WWW_FILES = $(wildcard www/*)
install: all
	install -d $(DESTDIR)$(SBINDIR) $(DESTDIR)$(BINDIR) $(DESTDIR)$(MANDIR)/man1 $(DESTDIR)$(WWWDIR) \
	    $(DESTDIR)$(MANDIR)/man8 $(DESTDIR)$(DOCDIR) $(DESTDIR)$(UNITDIR) \
	    $(DESTDIR)$(SYSUSERSDIR) $(DESTDIR)$(UDEVRULESDIR) $(DESTDIR)$(SYSCONFDIR)/impactd \
	    $(DESTDIR)$(MODDIR)
	install -m 0755 $(B)/impactd $(DESTDIR)$(SBINDIR)/impactd
	install -m 0644 $(MODS) $(DESTDIR)$(MODDIR)/
	install -m 0755 $(B)/impactctl $(DESTDIR)$(BINDIR)/impactctl
	install -m 0644 docs/impactd.8 $(DESTDIR)$(MANDIR)/man8/impactd.8
	install -m 0644 docs/impactctl.1 $(DESTDIR)$(MANDIR)/man1/impactctl.1
	install -m 0644 config/impactd.conf docs/schema.md $(DESTDIR)$(DOCDIR)/
	install -m 0644 $(WWW_FILES) $(DESTDIR)$(WWWDIR)/
	sed 's|@SBINDIR@|$(SBINDIR)|g' systemd/impactd.service.in > $(DESTDIR)$(UNITDIR)/impactd.service
	chmod 0644 $(DESTDIR)$(UNITDIR)/impactd.service
	install -m 0644 systemd/impactd.sysusers $(DESTDIR)$(SYSUSERSDIR)/impactd.conf
	install -m 0644 systemd/60-impactd-iio.rules $(DESTDIR)$(UDEVRULESDIR)/60-impactd-iio.rules
	[ -e $(DESTDIR)$(SYSCONFDIR)/impactd/impactd.conf ] || \
	    install -m 0644 config/impactd.system.conf $(DESTDIR)$(SYSCONFDIR)/impactd/impactd.conf
uninstall:
	rm -f $(addprefix $(DESTDIR),$(INSTALLED))
	-rmdir $(DESTDIR)$(DOCDIR) $(DESTDIR)$(WWWDIR) $(DESTDIR)$(MODDIR) 2>/dev/null

# every tree: build, and build-SANITIZERS for each configuration made
clean:
	rm -rf $(BASE) $(BASE)-*

.SECONDARY:
.PHONY: all deps demo demo-web check test bench qcmap fuzz fuzz-ctl fuzz-replay fuzz-web install uninstall fixtures clean FORCE
-include $(shell find $(B) -name '*.d' 2>/dev/null)
