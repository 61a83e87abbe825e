/* The application image as the bootloader sees it. */
#ifndef HS_BOOT_APP_H
#define HS_BOOT_APP_H

#include <stdbool.h>

/* True when the record (boot_layout.h) is intact and the CRC of the bytes it
 * names matches: a whole image, as uploaded. */
bool boot_app_valid(void);
/* After a reset that kept SRAM: the checked word (boot_layout.h) equals the
 * record in flash, so boot_app_valid() passed for this very image. */
bool boot_app_checked(void);
/* The checked word: set to the record (after boot_app_valid passed), or
 * cleared (before anything may write flash). */
void boot_app_mark(bool checked);
/* Runs the application from its reset vector; never returns. */
void boot_app_start(void) __attribute__((noreturn));

#endif
