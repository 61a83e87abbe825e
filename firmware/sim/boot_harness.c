/* A board for the bootloader's end-to-end test: libsimavr's ATmega128 with
 * BOOTRST programmed, its flash and EEPROM kept in files (non-volatile across
 * runs: stopping the harness is a power cut), and UART0, the host link, on a
 * pseudo-terminal that avrdude or pyserial opens like /dev/ttyUSB0.
 *
 *   boot_harness FLASH EEPROM LINK [SPEED]
 *
 * FLASH is the raw 128 KB flash image and EEPROM the raw 4 KB EEPROM, both read
 * at start and written back on SIGTERM/SIGINT; LINK becomes a symlink to the
 * pty's slave. SPEED caps simulated time at that many times wall time (default
 * 1: avrdude's timeouts are wall-clock seconds, and the polled bootloader would
 * otherwise spin a core). Prints "ready" on stdout once the pty is up, and on
 * stderr "reset" at every reset and "application" whenever the bootloader
 * starts the application, with the simulated time. SIGUSR1 pulls the reset
 * pin: the core and its I/O reset, SRAM kept, MCUCSR EXTRF, as the chip.
 *
 * The firmware's other harness (harness.c, simavr://) runs the application
 * alone without a pty; this one is separate so neither constrains the other. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <simavr/avr_eeprom.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_irq.h>

#define F_CPU 16000000u
#define HOST_BAUD 250000u
#define BOOT_START 0x1F000u /* boot_layout.h HS_BOOT_START: BOOTSZ = 01, BOOTRST */
#define FLASH_SIZE 0x20000u
#define EEPROM_SIZE 4096u
/* simavr sends and receives 8N1 as 11 bit times a byte (simavr-notes.md) */
#define CYCLES_PER_BYTE (11u * F_CPU / HOST_BAUD)
#define SLICE 16000u /* cycles between pty polls and pacing: 1 ms */

static volatile sig_atomic_t stop, pin_reset;
#define MCUCSR_DATA_ADDR 0x54 /* ATmega128 MCUCSR: I/O 0x34 */
#define MCUCSR_EXTRF 0x02
static uint8_t out[8192];
static unsigned out_head, out_tail; /* bytes from UART0 TX waiting for the pty */

static void on_signal(int sig)
{
    (void)sig;
    stop = 1;
}

static void on_reset_pin(int sig)
{
    (void)sig;
    pin_reset = 1;
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (out_head - out_tail < sizeof out)
        out[out_head++ % sizeof out] = (uint8_t)value;
}

/* simavr's own sleep callback usleeps for the time to the next timer; after a
 * watchdog reset that can be a stale, far one, which would block the whole
 * harness. The main loop paces simulated time itself. */
static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

static int load(const char *path, uint8_t *dst, size_t n)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return -1;
    size_t got = fread(dst, 1, n, f);
    fclose(f);
    return got == n ? 0 : -1;
}

static int save(const char *path, const uint8_t *src, size_t n)
{
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (!f)
        return -1;
    size_t put = fwrite(src, 1, n, f);
    if (fclose(f) || put != n)
        return -1;
    return rename(tmp, path);
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + t.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    if (argc < 4 || argc > 5) {
        fprintf(stderr, "usage: %s FLASH EEPROM LINK [SPEED]\n", argv[0]);
        return 2;
    }
    const char *flash_path = argv[1], *eeprom_path = argv[2], *link_path = argv[3];
    double speed = argc == 5 ? atof(argv[4]) : 1.0;
    if (!(speed > 0)) {
        fprintf(stderr, "boot_harness: SPEED must be positive\n");
        return 2;
    }

    avr_t *avr = avr_make_mcu_by_name("atmega128");
    if (!avr) {
        fprintf(stderr, "boot_harness: simavr has no atmega128\n");
        return 1;
    }
    avr_init(avr);
    avr->frequency = F_CPU;
    avr->log = LOG_ERROR;
    if (avr->flashend + 1u != FLASH_SIZE || load(flash_path, avr->flash, FLASH_SIZE)) {
        fprintf(stderr, "boot_harness: %s: not a %u-byte flash image\n", flash_path, FLASH_SIZE);
        return 1;
    }
    uint8_t eeprom[EEPROM_SIZE];
    if (load(eeprom_path, eeprom, sizeof eeprom)) {
        fprintf(stderr, "boot_harness: %s: not a %u-byte EEPROM image\n", eeprom_path, EEPROM_SIZE);
        return 1;
    }
    avr_eeprom_desc_t ee = {.ee = eeprom, .offset = 0, .size = EEPROM_SIZE};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &ee);
    avr->sleep = no_sleep;
    avr->reset_pc = BOOT_START;
    avr->codeend = avr->flashend;
    avr_reset(avr);

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP); /* the bootloader polls */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_t *uart_out = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT);
    avr_irq_t *uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(uart_out, on_uart_out, NULL);

    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) || unlockpt(master)) {
        perror("boot_harness: pty");
        return 1;
    }
    const char *slave_name = ptsname(master);
    /* Held open, raw, so the slave never echoes the firmware's bytes back, and
     * the master never sees a hang-up between two clients. */
    int slave = open(slave_name, O_RDWR | O_NOCTTY);
    struct termios tio;
    if (slave < 0 || tcgetattr(slave, &tio)) {
        perror("boot_harness: pty slave");
        return 1;
    }
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    unlink(link_path);
    if (symlink(slave_name, link_path)) {
        perror("boot_harness: symlink");
        return 1;
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGUSR1, on_reset_pin);
    printf("ready %s\n", slave_name);
    fflush(stdout);

    uint8_t in[4096];
    unsigned in_len = 0, in_pos = 0;
    uint64_t cycles = 0, last = 0, next_rx = 0, next_io = 0; /* cycles: monotonic across resets */
    uint32_t resets = 0;
    double t0 = now_s();
    int rc = 0;
    while (!stop) {
        if (pin_reset) { /* simavr's reset leaves SRAM as it was */
            pin_reset = 0;
            avr_reset(avr);
            avr->data[MCUCSR_DATA_ADDR] = MCUCSR_EXTRF;
        }
        if (avr->pc == BOOT_START) /* the reset vector: nothing else jumps there */
            fprintf(stderr, "reset %u at %.6f s\n", ++resets, (double)cycles / F_CPU);
        else if (avr->pc == 0) /* the application's reset vector, reached from the bootloader */
            fprintf(stderr, "application at %.6f s\n", (double)cycles / F_CPU);
        uint64_t before = avr->cycle;
        int state = avr_run(avr);
        if (avr->cycle < before) /* newer simavr restarts the count at a reset */
            last = avr->cycle;
        cycles += avr->cycle - last;
        last = avr->cycle;
        if (state == cpu_Crashed) {
            fprintf(stderr, "boot_harness: the core crashed at pc 0x%05X\n", avr->pc);
            rc = 3;
            break;
        }
        if (in_pos < in_len && cycles >= next_rx) {
            avr_raise_irq(uart_in, in[in_pos++]);
            next_rx = cycles + CYCLES_PER_BYTE;
        }
        if (cycles < next_io)
            continue;
        next_io = cycles + SLICE;
        while (out_tail != out_head) {
            unsigned n = out_head - out_tail, at = out_tail % sizeof out;
            if (n > sizeof out - at)
                n = sizeof out - at;
            ssize_t w = write(master, out + at, n);
            if (w <= 0)
                break;
            out_tail += (unsigned)w;
        }
        if (in_pos == in_len) {
            ssize_t r = read(master, in, sizeof in);
            in_len = r > 0 ? (unsigned)r : 0;
            in_pos = 0;
        }
        double ahead = (double)cycles / F_CPU / speed - (now_s() - t0);
        if (ahead > 0.002)
            usleep((useconds_t)(ahead * 1e6));
    }
    fprintf(stderr, "stopped at %.3f s, pc 0x%05X, state %d, I %d\n", (double)cycles / F_CPU, avr->pc, avr->state, avr->sreg[7]);
    avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &ee);
    if (save(flash_path, avr->flash, FLASH_SIZE) || save(eeprom_path, ee.ee, EEPROM_SIZE)) {
        perror("boot_harness: saving flash and EEPROM");
        rc = 1;
    }
    unlink(link_path);
    close(slave);
    close(master);
    return rc;
}
