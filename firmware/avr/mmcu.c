/* simavr reads the MCU and clock from this section. It links at 0x910000,
 * outside flash (see mk/firmware.mk), and the .hex takes only .text and
 * .data, so the section never reaches the chip. */
#include "avr_mcu_section.h"

AVR_MCU(F_CPU, "atmega128");
