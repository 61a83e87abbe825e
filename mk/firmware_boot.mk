# The serial bootloader (firmware/boot): STK500v2 over the host link in the
# ATmega128's 4 KB boot section, the signed application image it checks at
# boot, the ISP image (both) that make flash writes, make flash-serial, and
# the end-to-end test's simavr harness (real avrdude through a pty).
APT_PACKAGES += gcc gcc-avr avr-libc binutils-avr avrdude libsimavr-dev simavr
TEST_DEPS += boot boot-harness

BOOT_BUILD := $(FW_BUILD)/boot
BOOT_ELF := $(BOOT_BUILD)/boot.elf
BOOT_HEX := $(BOOT_BUILD)/boot.hex
BOOT_SRCS := $(sort $(wildcard firmware/boot/*.c))
BOOT_OBJS := $(patsubst firmware/boot/%.c,$(BOOT_BUILD)/obj/%.o,$(BOOT_SRCS))
# The addresses are firmware/boot/boot_layout.h's: HS_BOOT_START, HS_BOOT_ID_ADDR
# and HS_STACK_TOP (0x800000 is the linker's SRAM offset); a test checks them.
BOOT_START := 0x1F000
BOOT_ID_ADDR := 0x1FFF8
BOOT_STACK := -Wl,--defsym=__stack=0x8010F5
BOOT_CFLAGS := $(FW_MCU) -DF_CPU=16000000UL -DHS_HOST_BAUD=$(HOST_BAUD)UL \
  -Os -std=c99 -Wall -Wextra -Werror -ffunction-sections -fdata-sections -MMD -MP -Ifirmware/boot
BOOT_LDFLAGS := $(FW_MCU) -Wl,--gc-sections -Wl,--section-start=.text=$(BOOT_START) \
  -Wl,--section-start=.boot_id=$(BOOT_ID_ADDR) -Wl,--undefined=hs_boot_id $(BOOT_STACK) \
  -Wl,-Map=$(BOOT_BUILD)/boot.map

# The application with its record (length and CRC), for the bootloader, and
# both images together for ISP. FW_IMAGE is the one tool that writes them.
FW_IMAGE := $(PYTHON) host/helisnake/cli/firmware_image.py
FW_SIGNED := $(FW_BUILD)/helisnake-signed.hex
FW_ISP := $(FW_BUILD)/helisnake-isp.hex

.PHONY: boot boot-size boot-harness flash-serial
boot: $(BOOT_HEX) $(FW_SIGNED) $(FW_ISP)
firmware: $(FW_SIGNED)

$(BOOT_BUILD)/obj/%.o: firmware/boot/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(BOOT_CFLAGS) -c $< -o $@

$(BOOT_ELF): $(BOOT_OBJS)
	$(AVR_CC) $(BOOT_LDFLAGS) $^ -o $@

$(BOOT_HEX): $(BOOT_ELF)
	$(AVR_OBJCOPY) -j .text -j .data -j .boot_id -O ihex $< $@

-include $(BOOT_OBJS:.o=.d)

$(FW_SIGNED): $(FW_HEX) host/helisnake/cli/firmware_image.py
	$(FW_IMAGE) sign $< $@

$(FW_ISP): $(FW_SIGNED) $(BOOT_HEX)
	$(FW_IMAGE) combine $(FW_SIGNED) $(BOOT_HEX) $@

size: boot-size
flash: $(FW_ISP)
boot-size: $(FW_SIGNED) $(BOOT_HEX)
	$(FW_IMAGE) size --app $(FW_SIGNED) --boot $(BOOT_HEX) --app-budget $(FW_FLASH_MAX)

# make flash-serial PORT=/dev/ttyUSB0: a new application over the host link,
# through the bootloader (helisnake firmware update does the whole job).
flash-serial: $(FW_SIGNED) | venv
	@test -n "$(strip $(PORT))" || { echo "PORT is not set: make flash-serial PORT=<the bridge's serial port, e.g. /dev/ttyUSB0>" >&2; exit 1; }
	$(VENV)/bin/helisnake firmware update --port $(PORT) --image $(FW_SIGNED) --baud $(HOST_BAUD)

# The end-to-end test's board: libsimavr, UART0 on a pseudo-terminal.
BOOT_HARNESS := $(BUILD)/boot-harness
boot-harness: $(BOOT_HARNESS)
$(BOOT_HARNESS): firmware/sim/boot_harness.c
	@mkdir -p $(@D)
	gcc -std=gnu99 -O2 -Wall -Wextra -Werror $< -lsimavr -o $@
