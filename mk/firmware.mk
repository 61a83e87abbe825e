# ATmega128 bridge firmware: build, size, flash, fuses and EEPROM reset.
# The ELF is the production image and nothing else: no simulator section, no
# simavr header path. The simavr harness names the MCU and clock itself
# (hs_sim_new), so the system tests run exactly the image that is flashed.
APT_PACKAGES += gcc-avr avr-libc binutils-avr avrdude libsimavr-dev
TEST_DEPS += firmware

FW_BUILD ?= firmware/build
FW_ELF := $(FW_BUILD)/helisnake.elf
FW_HEX := $(FW_BUILD)/helisnake.hex
AVR_CC ?= avr-gcc
AVR_OBJCOPY ?= avr-objcopy
AVR_SIZE ?= avr-size
AVR_OBJDUMP ?= avr-objdump
AVRDUDE ?= avrdude
# Host line rate (firmware/core/config.h says why 250000); a rate outside the
# datasheet's recommended receiver error is refused unless HOST_BAUD_INEXACT=1.
HOST_BAUD ?= 250000
HOST_BAUD_INEXACT ?=
# The patch level HELLO reports, when a build must differ from the spec's
# (an image to tell apart after an upload); major and minor stay the spec's.
FW_VERSION_PATCH ?=

# The chip, named to the compiler once (core-check builds the core for it too).
FW_MCU := -mmcu=atmega128

# r2-r5 belong to the hand-written UART interrupt handlers (firmware/avr/isr_asm.h):
# no C code of the image may use them, so every object is compiled with these.
HS_ISR_FIXED := -ffixed-r2 -ffixed-r3 -ffixed-r4 -ffixed-r5

FW_SRCS := $(sort $(wildcard firmware/core/*.c)) $(sort $(wildcard firmware/avr/*.c))
FW_OBJS := $(patsubst firmware/%.c,$(FW_BUILD)/obj/%.o,$(FW_SRCS))
FW_CFLAGS := $(FW_MCU) $(HS_ISR_FIXED) -DF_CPU=16000000UL -DHS_HOST_BAUD=$(HOST_BAUD)UL \
  $(if $(filter 1,$(HOST_BAUD_INEXACT)),-DHS_HOST_BAUD_INEXACT_OK) \
  -Os -std=c99 -Wall -Wextra -Werror -ffunction-sections -fdata-sections \
  -fstack-usage -MMD -MP -Ifirmware/core -Ifirmware/avr -Ifirmware/boot \
  $(if $(strip $(FW_VERSION_PATCH)),-DHS_FW_VERSION_PATCH=$(strip $(FW_VERSION_PATCH)))
# The stack starts below the bootloader's request word (firmware/boot/boot_layout.h).
FW_LDFLAGS := $(FW_MCU) -Wl,--gc-sections -Wl,-Map=$(FW_BUILD)/helisnake.map -Wl,--defsym=__stack=0x8010F5

# Budgets: flash <= 32 KB, static SRAM <= 2 KB; the ATmega128 has 4 KB SRAM.
FW_FLASH_MAX := 32768
FW_SRAM_MAX := 2048
FW_SRAM_TOTAL := 4096

.PHONY: firmware size flash fuses
firmware: $(FW_ELF) $(FW_HEX)

# mk/firmware.mk too: a flag changed here (HS_ISR_FIXED above all) rebuilds every object
$(FW_BUILD)/obj/%.o: firmware/%.c mk/firmware.mk
	@mkdir -p $(@D)
	$(AVR_CC) $(FW_CFLAGS) -c $< -o $@

$(FW_ELF): $(FW_OBJS)
	$(AVR_CC) $(FW_LDFLAGS) $^ -o $@

$(FW_HEX): $(FW_ELF)
	$(AVR_OBJCOPY) -j .text -j .data -O ihex $< $@

-include $(FW_OBJS:.o=.d)

size: $(FW_ELF)
	$(PYTHON) firmware/avr/fw_size.py --elf $(FW_ELF) --su-dir $(FW_BUILD)/obj \
	  --objdump $(AVR_OBJDUMP) --size $(AVR_SIZE) \
	  --flash-max $(FW_FLASH_MAX) --sram-max $(FW_SRAM_MAX) --sram-total $(FW_SRAM_TOTAL)

# Programming over ISP, e.g. make flash PROGRAMMER=usbasp PORT=usb
# or PROGRAMMER=avrisp2 PORT=usb, PROGRAMMER=stk500v2 PORT=/dev/ttyUSB0.
#   BITCLOCK: avrdude -B, the ISP clock period in us. A factory-fresh chip
#     runs on its 1 MHz RC oscillator and the ISP clock must stay below a
#     quarter of the CPU clock: make fuses BITCLOCK=10 the first time.
#   AVRDUDE_FLAGS: anything else avrdude needs, e.g. Arduino as ISP:
#     PROGRAMMER=avrisp PORT=/dev/ttyACM0 AVRDUDE_FLAGS="-b 19200".
PROGRAMMER ?=
PORT ?=
BITCLOCK ?=
AVRDUDE_FLAGS ?=
ISP_TARGETS := flash fuses eeprom-reset
ifneq ($(filter $(ISP_TARGETS),$(MAKECMDGOALS)),)
ifeq ($(strip $(PROGRAMMER)),)
$(error PROGRAMMER is not set: make $(filter $(ISP_TARGETS),$(MAKECMDGOALS)) PROGRAMMER=<avrdude -c name, e.g. usbasp> PORT=<avrdude -P port, e.g. usb or /dev/ttyUSB0>)
endif
ifeq ($(strip $(PORT)),)
$(error PORT is not set: make $(filter $(ISP_TARGETS),$(MAKECMDGOALS)) PROGRAMMER=$(PROGRAMMER) PORT=<avrdude -P port, e.g. usb or /dev/ttyUSB0>)
endif
endif
AVRDUDE_CMD := $(AVRDUDE) -p m128 -c $(PROGRAMMER) -P $(PORT)$(if $(strip $(BITCLOCK)), -B $(strip $(BITCLOCK)))$(if $(strip $(AVRDUDE_FLAGS)), $(strip $(AVRDUDE_FLAGS)))

# The fuse bytes, in this one place (firmware/HARDWARE.md explains them and a
# test checks its table against these):
#   lfuse 0x3F: CKSEL=1111 crystal, SUT=11 16K CK + 65 ms start-up,
#               BODEN on, BODLEVEL 4.0 V (16 MHz needs 4.5-5.5 V)
#   hfuse 0xC2: OCDEN off, JTAGEN off, SPIEN on, CKOPT on (crystal > 8 MHz),
#               EESAVE on (config survives reflashing), BOOTSZ=01 (4 KB boot
#               section at 0x1F000), BOOTRST on (reset into the bootloader)
#   efuse 0xFE: M103C off (factory default is ATmega103 mode!), WDTON on
#   lock  0xEF: BLB1 mode 2 (SPM cannot write the boot section: the bootloader
#               never overwrites itself), BLB0 and LB unrestricted. Written by
#               make flash, after the flash: an ISP chip erase clears it.
LFUSE := 0x3F
HFUSE := 0xC2
EFUSE := 0xFE
LOCK := 0xEF

.PHONY: eeprom-reset
# The fuses are verified first: a chip still in its factory ATmega103 mode
# (M103C) or on its RC oscillator "flashes fine" and then never runs. avrdude
# stops at the first mismatch, before the flash is touched; it reads every
# written byte back and compares (no -V). The image is the ISP one: the
# bootloader and the signed application (mk/firmware_boot.mk), then the lock.
flash: $(FW_HEX)
	@echo "checking the fuses (lfuse $(LFUSE), hfuse $(HFUSE), efuse $(EFUSE)); on a mismatch run make fuses first"
	$(AVRDUDE_CMD) -U lfuse:v:$(LFUSE):m -U hfuse:v:$(HFUSE):m -U efuse:v:$(EFUSE):m
	$(AVRDUDE_CMD) -U flash:w:$(FW_ISP):i -U lock:w:$(LOCK):m

fuses:
	$(AVRDUDE_CMD) -U lfuse:w:$(LFUSE):m -U hfuse:w:$(HFUSE):m -U efuse:w:$(EFUSE):m

# Erases the stored config (both EEPROM slots, firmware/avr/eeprom_config.h):
# the bridge boots with defaults, CONFIG_DEFAULTED, and no boot wheel stop.
FW_EEPROM_BLANK := $(FW_BUILD)/eeprom-blank.hex
$(FW_EEPROM_BLANK):
	@mkdir -p $(@D)
	head -c 128 /dev/zero | tr '\000' '\377' > $(@:.hex=.bin)
	$(AVR_OBJCOPY) -I binary -O ihex $(@:.hex=.bin) $@
eeprom-reset: $(FW_EEPROM_BLANK)
	$(AVRDUDE_CMD) -U eeprom:w:$(FW_EEPROM_BLANK):i
