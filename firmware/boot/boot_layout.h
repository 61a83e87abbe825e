/* Where the bootloader and the application meet: the flash split, the
 * application's record (length and CRC, checked at every boot) and the SRAM
 * word by which the application asks for the bootloader across a watchdog
 * reset. Included by the bootloader (firmware/boot) and by the application's
 * hook (firmware/avr/bootloader.c); host/helisnake/cli/firmware_image.py
 * writes the record and a test checks its constants against these. */
#ifndef HS_BOOT_LAYOUT_H
#define HS_BOOT_LAYOUT_H

/* BOOTSZ = 01: a 2048-word (4 KB) boot section at the top of the 128 KB flash;
 * BOOTRST programmed: the reset vector is its first word. */
#define HS_BOOT_START 0x1F000UL
#define HS_BOOT_SIZE 4096u
#define HS_FLASH_PAGE 256u /* SPM page of the ATmega128, bytes */

/* The application's record, the last 8 bytes of the application section:
 * length (u32, bytes from address 0), CRC-16/CCITT-FALSE of those bytes (u16),
 * and HS_APP_MAGIC (u16), all little-endian. It sits alone in the section's
 * last page, which the bootloader erases before it writes any other page of
 * an upload, and which avrdude writes last (pages go up in address order):
 * until the whole image is in, the record is blank and the image never runs. */
#define HS_APP_RECORD 0x1EFF8UL
#define HS_APP_RECORD_PAGE (HS_APP_RECORD & ~(unsigned long)(HS_FLASH_PAGE - 1u))
#define HS_APP_MAX HS_APP_RECORD_PAGE /* an image ends below the record's page */
#define HS_APP_MAGIC 0x5348u          /* "HS" */

/* The bootloader's identity, the last 8 bytes of flash (section .boot_id):
 * the application offers ENTER_BOOTLOADER only when it finds it. */
#define HS_BOOT_ID_ADDR 0x1FFF8UL
#define HS_BOOT_ID "HSBOOT01"
#define HS_BOOT_ID_LEN 8u

/* The request word, the top two bytes of SRAM. Both images start their stack
 * below it (-Wl,--defsym=__stack=HS_STACK_TOP, mk/firmware.mk and mk/boot.mk),
 * the C start-up code never clears it, and a watchdog reset keeps SRAM. The
 * bootloader stays only for HS_BOOT_REQUEST_MAGIC after a watchdog reset, and
 * clears it as it reads it. */
#define HS_BOOT_REQUEST_ADDR 0x10FEu
#define HS_BOOT_REQUEST_MAGIC 0xB007u

/* The checked word, the 8 bytes below the request word: a copy of the
 * application's record, left by the bootloader once the CRC check passed and
 * cleared before it serves avrdude. After a watchdog, reset-pin or brown-out
 * reset (SRAM kept; not after a power-on, MCUCSR PORF) a copy equal to the
 * record in flash stands for the check: flash changes only through this
 * bootloader (the lock bits) or an ISP chip erase, which blanks the record,
 * so the application restarts at once and the boot stop is not delayed by
 * the check (1.4 ms per KB of application). */
#define HS_BOOT_CHECKED_ADDR 0x10F6u
#define HS_STACK_TOP 0x10F5u

#endif
