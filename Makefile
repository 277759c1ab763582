# satloc: the README's two commands (make demo, make test) and the other targets of
# DESIGN §8. Everything builds under build/; generated data goes to data/, results to
# results/ (both git-ignored).
SHELL := /bin/bash
.DEFAULT_GOAL := build

.PHONY: setup build test demo bench dataset clean

setup:
	@tools/setup.sh

build: setup
	@tools/build.sh

test: build
	@tools/run_tests.sh

demo: build
	@echo "make demo: the demo drive (simulate, localize, summary) comes with the end-to-end"
	@echo "issue; it is not there yet. Today you can build, test and run map_server:"
	@echo "  . build/env.sh && roslaunch satloc map_server.launch map:=<bundle folder>"
	@exit 2

bench: build
	@tools/run_bench.sh

dataset: build
	@echo "make dataset: the simulator is not there yet."
	@exit 2

clean:
	rm -rf build
