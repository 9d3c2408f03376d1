# Build generated/wam7 into a static library and link main.c against it:
#     make -f tests/firmware/Makefile [GENERATED=generated/wam7] [BUILD=build/firmware]
GENERATED ?= generated/wam7
BUILD ?= build/firmware
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Werror -pedantic
HERE := $(dir $(lastword $(MAKEFILE_LIST)))

$(BUILD)/main: $(HERE)main.c $(BUILD)/libwam7_dynamics.a
	$(CC) $(CFLAGS) -I$(GENERATED) -o $@ $< -L$(BUILD) -lwam7_dynamics -lm

$(BUILD)/libwam7_dynamics.a: $(BUILD)/wam7_dynamics.o
	$(AR) rcs $@ $^

$(BUILD)/wam7_dynamics.o: $(GENERATED)/wam7_dynamics.c $(GENERATED)/wam7_dynamics.h
	mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -I$(GENERATED) -c -o $@ $<
