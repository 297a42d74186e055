# Build the minimal C FMI host and the interpreter preload library with the system compiler.
#   make -C host [PY=../.venv/bin/python]     -> host/build/sins_host, host/build/libsins_pyembed.so
# PY is the Python whose interpreter the FMUs will run in (its libpython is linked into the
# preload library, with an rpath, so LD_PRELOAD=host/build/libsins_pyembed.so is all a host needs
# besides PYTHONHOME/PYTHONPATH; see host/README.md).
CC ?= cc
PY ?= ../.venv/bin/python
BUILD := build
PYINC := $(shell $(PY) -c "import sysconfig; print(sysconfig.get_paths()['include'])")
PYLIBDIR := $(shell $(PY) -c "import sysconfig; print(sysconfig.get_config_var('LIBDIR'))")
PYLDVER := $(shell $(PY) -c "import sysconfig; print(sysconfig.get_config_var('LDVERSION'))")
CFLAGS ?= -O2 -g -Wall -Wextra

.PHONY: all clean
all: $(BUILD)/sins_host $(BUILD)/libsins_pyembed.so $(BUILD)/libsins_fmufix.so

$(BUILD)/sins_host: sins_host.c | $(BUILD)
	$(CC) $(CFLAGS) -o $@ $< -ldl

$(BUILD)/libsins_pyembed.so: pyembed.c | $(BUILD)
	$(CC) $(CFLAGS) -shared -fPIC -I$(PYINC) -o $@ $< -L$(PYLIBDIR) -lpython$(PYLDVER) -Wl,-rpath,$(PYLIBDIR)

$(BUILD)/libsins_fmufix.so: fmufix.c | $(BUILD)
	$(CC) $(CFLAGS) -shared -fPIC -o $@ $<

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)
