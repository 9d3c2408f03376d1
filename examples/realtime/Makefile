# The real-time example: make -C examples/realtime [GENERATED=../../generated/wam7] [BUILD=build]
#     ./build/realtime [-f FAULT_AT] [-s STALL_AT] [-c CPU] [-p PRIORITY] [SECONDS [RATE_HZ ...]]
# The dynamics are every .c of the folder but the controller's (wam7_dynamics.c, the core, and
# the model terms' units: wam7_regressor.c, ...). gains.h is written by design_gains.py.
GENERATED ?= ../../generated/wam7
BUILD ?= build
CFLAGS ?= -std=c99 -O2 -ffp-contract=off -Wall -Wextra -Werror -pedantic -Wconversion
HERE := $(dir $(lastword $(MAKEFILE_LIST)))
DYNAMICS := $(filter-out $(GENERATED)/wam7_controller.c,$(wildcard $(GENERATED)/wam7_*.c))
SOURCES := $(HERE)realtime.c $(HERE)device.c $(HERE)model_plant.c

$(BUILD)/realtime: $(SOURCES) $(HERE)device.h $(HERE)model_plant.h $(HERE)gains.h $(GENERATED)/wam7_controller.c \
		$(GENERATED)/wam7_controller.h $(DYNAMICS) $(GENERATED)/wam7_dynamics.h
	mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -I$(GENERATED) -I$(HERE) -o $@ $(SOURCES) $(GENERATED)/wam7_controller.c $(DYNAMICS) -lm
