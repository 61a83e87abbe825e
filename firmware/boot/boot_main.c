/* The serial bootloader: at every reset it decides between the application
 * and itself, then serves avrdude (stk500v2.h) until avrdude is done, and
 * restarts the chip into the new application. No interrupts, no heap. */
#include <avr/io.h>
#include <avr/wdt.h>
#include <stdbool.h>
#include <stdint.h>

#include "boot_app.h"
#include "boot_layout.h"
#include "boot_uart.h"
#include "stk500v2.h"

/* Found by the application (firmware/avr/bootloader.c) at the top of flash. */
/* Rooted by the link (--undefined=hs_boot_id, mk/firmware_boot.mk); no NUL. */
extern const char hs_boot_id[HS_BOOT_ID_LEN];
__attribute__((section(".boot_id"), used)) const char hs_boot_id[HS_BOOT_ID_LEN] = HS_BOOT_ID;

int main(void)
{
    /* WDTON keeps the watchdog running from reset at its shortest period:
     * give the check and each command room, fed as they go. */
    wdt_enable(WDTO_500MS);
    volatile uint16_t *request = (volatile uint16_t *)HS_BOOT_REQUEST_ADDR;
    /* MCUCSR is left for the application, which reports it (reset STATUS). */
    uint8_t cause = MCUCSR;
    bool asked = *request == HS_BOOT_REQUEST_MAGIC && (cause & (1u << WDRF));
    *request = 0;
    if (!asked) {
        /* A reset that kept SRAM, after this image's check: it stands
         * (boot_layout.h). Otherwise the whole check, remembered. */
        if ((cause && !(cause & (1u << PORF)) && boot_app_checked()) || boot_app_valid()) {
            boot_app_mark(true);
            boot_app_start();
        }
    }
    boot_app_mark(false); /* flash may change from here on */

    boot_uart_init();
    stk500v2_serve();
    /* A watchdog reset: the application starts from a clean chip if its new
     * image checks out, and this loader serves again if not. */
    wdt_enable(WDTO_15MS);
    for (;;) {
    }
}
