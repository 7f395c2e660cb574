/* fjedr-simavr: the unchanged firmware ELF on simavr's ATmega328P, its UART on a pseudo-terminal
 * (that hardware_bridge opens as its serial port), its pins and ADC inputs joined to the project's
 * plant through a pipe, paced to real time.
 *
 *   fjedr-simavr --elf build/fjedr_board.elf --port /tmp/rig.pty [--step-us 1000] [--noise-mv 2.5] [--seed 1]
 *
 * This program models no physics: fjedr_ros/rig/firmware_rig.py runs the core's plant and speaks to
 * it over stdin/stdout in fixed little-endian records, one exchange per step of the chip's time:
 *   in  (analog_t)  the wiper voltage of every ADC input for the coming step (uV), and the
 *                   amplifier's fault line (1: asserted, pin PD2 pulled low)
 *   out (report_t)  over the step just run: the cycles the forward and the reverse PWM pin were
 *                   high while the driver was enabled (see account()), the cycles the CPU was awake, its
 *                   state, and how many SAMPLE frames it has sent
 * The analog front end is here: each conversion reads the step's voltage plus Gaussian noise of
 * --noise-mv (the wiper's and the ADC's own, which dithers the 16-fold oversampling).
 * The chip's time runs at most 100 us ahead of the wall clock; behind it, it runs flat out and
 * counts how far it fell behind (printed at the end). EOF on stdin ends it. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <math.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <avr_adc.h>
#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_irq.h>

#define ADC_INPUTS 2
#define PACE_US 100                 /* the chip's time is held to the wall clock this finely */

typedef struct __attribute__((packed)) {
    uint32_t microvolts[ADC_INPUTS];
    uint8_t amplifier_fault;
    uint8_t pad[3];
} analog_t;

typedef struct __attribute__((packed)) {
    uint64_t cycle;                 /* the chip's cycle count at the end of the step */
    uint32_t step_cycles;
    uint32_t forward_high;          /* cycles OC1A was high with the driver enabled (rounded) */
    uint32_t reverse_high;
    uint32_t awake;                 /* cycles the CPU ran (not asleep) */
    uint8_t enabled;                /* the driver enable pin at the step's end */
    uint8_t state;                  /* simavr's cpu state */
    uint16_t samples;               /* SAMPLE frames the chip has begun to send, in all */
    uint16_t sample_seq;            /* the seq of SAMPLE frame number seq_of (the request's) */
    uint16_t seq_of;                /* 0 until the first SAMPLE's seq is out */
} report_t;

static avr_t *avr;
static int master = -1;
static const char *port_link;
static double noise_mv = 2.5;
static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static analog_t analog;
static avr_irq_t *adc_irq;

/* The H-bridge inputs, as the timer drives them. simavr 1.6 (Debian's) does not drive OC1A/OC1B
 * from the timer in fast PWM (its bug #331, fixed in 1.8), so the pins are computed from the
 * registers that set them, as the datasheet says (mode 14, non-inverting: high for OCR1x + 1 of
 * ICR1 + 1 clocks while COM1x1 is set), and integrated over the step. The registers are read after
 * every instruction, so each change of the drive counts from the cycle it was made in; a 16 kHz
 * period is 1,000 cycles, so the drive over a step is its mean to well within a cycle. */
#define TCCR1A 0x80
#define ICR1 0x86
#define OCR1A 0x88
#define OCR1B 0x8A
#define DDRD 0x2A
#define PORTD 0x2B
#define COM1A1 7
#define COM1B1 5
#define ENABLE_PIN 7
static uint64_t last_account;
static double high[2];              /* cycles of full drive, forward and reverse, this step */
static double drive[2];             /* the fraction of each cycle the pins are high, now */

static uint16_t reg16(uint16_t addr)
{
    return (uint16_t)(avr->data[addr] | (avr->data[addr + 1] << 8));
}

static uint8_t driver_enabled(void)
{
    uint8_t bit = 1u << ENABLE_PIN;
    return (avr->data[DDRD] & bit) && (avr->data[PORTD] & bit);
}

static double compare_output(uint8_t com_bit, uint16_t ocr)
{
    if (!(avr->data[TCCR1A] & (1u << com_bit)))
        return 0.0;
    double period = reg16(ICR1) + 1.0;
    double on = ocr + 1.0;
    return on > period ? 1.0 : on / period;
}

/* Add the drive since the last call, then read the registers anew: called after every
 * instruction (cheap beside simavr's own work) and at the step's end. */
static void account(void)
{
    uint64_t now = avr->cycle;
    high[0] += drive[0] * (double)(now - last_account);
    high[1] += drive[1] * (double)(now - last_account);
    last_account = now;
    uint8_t on = driver_enabled();
    drive[0] = on ? compare_output(COM1A1, reg16(OCR1A)) : 0.0;
    drive[1] = on ? compare_output(COM1B1, reg16(OCR1B)) : 0.0;
}

/* the UART, host to chip */
static uint8_t pending[4096];
static size_t pending_n, pending_at;
static int uart_off;
static avr_irq_t *uart_input;
static unsigned long lost_output;

static void die(const char *what)
{
    fprintf(stderr, "fjedr-simavr: %s: %s\n", what, strerror(errno));
    exit(2);
}

static double gaussian(void)
{
    /* xorshift64*, Box-Muller: seeded by --seed, so a run's noise repeats */
    double u[2];
    for (int i = 0; i < 2; i++) {
        rng_state ^= rng_state >> 12;
        rng_state ^= rng_state << 25;
        rng_state ^= rng_state >> 27;
        u[i] = ((rng_state * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
    }
    return sqrt(-2.0 * log(u[0] + 1e-300)) * cos(2.0 * M_PI * u[1]);
}

static void on_conversion(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    union { avr_adc_mux_t mux; uint32_t v; } e = {.v = value};   /* as avr_adc.c raises it */
    avr_adc_mux_t mux = e.mux;
    if (mux.kind != ADC_MUX_SINGLE || mux.src >= ADC_INPUTS)
        return;
    double mv = analog.microvolts[mux.src] / 1000.0 + noise_mv * gaussian();
    if (mv < 0)
        mv = 0;
    avr_raise_irq(adc_irq + mux.src, (uint32_t)lrint(mv));
}

static void feed_uart(void)
{
    while (!uart_off && pending_at < pending_n)
        avr_raise_irq(uart_input, pending[pending_at++]);
    if (pending_at == pending_n)
        pending_at = pending_n = 0;
}

static void on_xon(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    uart_off = 0;
    feed_uart();
}

static void on_xoff(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    uart_off = 1;
}

/* the chip's output is watched for one thing only, its SAMPLE frames (sync pair and type, then the
 * seq): the plant's link leaves its support when the run's first sample is taken, and each
 * frame's seq names the request it answers (the host's sample k; a host that stalled skips ks) */
static uint16_t samples_sent;
static uint32_t last_three;
static int seq_bytes = -1;          /* of the SAMPLE frame begun last, read so far (-1: none) */
static uint16_t seq_building, sample_seq, seq_of;

static void on_output(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)param;
    uint8_t byte = (uint8_t)value;
    if (seq_bytes >= 0) {           /* little-endian, right after the type */
        seq_building |= (uint16_t)(byte << (8 * seq_bytes));
        if (++seq_bytes == 2) {
            sample_seq = seq_building;
            seq_of = samples_sent;
            seq_bytes = -1;
        }
    }
    last_three = ((last_three << 8) | byte) & 0xFFFFFF;
    if (last_three == 0xA55A82) {
        samples_sent++;
        seq_bytes = 0;
        seq_building = 0;
    }
    if (write(master, &byte, 1) != 1)
        lost_output++;              /* nobody has the port open, or its buffer is full */
}

static void poll_port(void)
{
    if (pending_n == sizeof pending)
        return;
    ssize_t n = read(master, pending + pending_n, sizeof pending - pending_n);
    if (n > 0) {
        pending_n += (size_t)n;
        feed_uart();
    }
}

static void no_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a; (void)how_long;        /* pacing is ours (pace()), not simavr's usleep */
}

static void open_port(void)
{
    int slave;
    char name[256];
    if (openpty(&master, &slave, name, NULL, NULL) < 0)
        die("openpty");
    struct termios t;
    tcgetattr(slave, &t);
    cfmakeraw(&t);
    tcsetattr(slave, TCSANOW, &t);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    /* the slave stays open here too: the master then never reads EIO between two openings */
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp%d", port_link, (int)getpid());
    unlink(tmp);
    if (symlink(name, tmp) < 0 || rename(tmp, port_link) < 0)
        die("linking the port");
    fprintf(stderr, "fjedr-simavr: %s -> %s\n", port_link, name);
}

static void remove_port(void)
{
    if (port_link)
        unlink(port_link);
}

static void on_signal(int sig)
{
    remove_port();
    signal(sig, SIG_DFL);
    raise(sig);
}

static int read_all(void *buf, size_t n)
{
    uint8_t *p = buf;
    while (n) {
        ssize_t got = read(0, p, n);
        if (got == 0)
            return 0;
        if (got < 0) {
            if (errno == EINTR)
                continue;
            die("reading the plant's pipe");
        }
        p += got;
        n -= (size_t)got;
    }
    return 1;
}

static void write_all(const void *buf, size_t n)
{
    const uint8_t *p = buf;
    while (n) {
        ssize_t put = write(1, p, n);
        if (put < 0) {
            if (errno == EINTR)
                continue;
            die("writing the plant's pipe");
        }
        p += put;
        n -= (size_t)put;
    }
}

static struct timespec start;
static double behind_max_us;

/* Hold the chip's time to the wall clock: sleep while it is ahead. */
static void pace(void)
{
    double chip_us = avr->cycle * 1e6 / avr->frequency;
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    double wall_us = (now.tv_sec - start.tv_sec) * 1e6 + (now.tv_nsec - start.tv_nsec) / 1e3;
    if (chip_us > wall_us) {
        double t = start.tv_sec + start.tv_nsec / 1e9 + chip_us / 1e6;
        struct timespec until = {.tv_sec = (time_t)t, .tv_nsec = (long)((t - (time_t)t) * 1e9)};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &until, NULL);
    } else if (wall_us - chip_us > behind_max_us) {
        behind_max_us = wall_us - chip_us;
    }
}

int main(int argc, char **argv)
{
    const char *elf = NULL;
    unsigned step_us = 1000, seed = 1;
    static struct option options[] = {
        {"elf", required_argument, 0, 'e'}, {"port", required_argument, 0, 'p'},
        {"step-us", required_argument, 0, 's'}, {"noise-mv", required_argument, 0, 'n'},
        {"seed", required_argument, 0, 'r'}, {0, 0, 0, 0}};
    for (int c; (c = getopt_long(argc, argv, "", options, NULL)) != -1;) {
        switch (c) {
        case 'e': elf = optarg; break;
        case 'p': port_link = optarg; break;
        case 's': step_us = (unsigned)strtoul(optarg, NULL, 10); break;
        case 'n': noise_mv = strtod(optarg, NULL); break;
        case 'r': seed = (unsigned)strtoul(optarg, NULL, 10); break;
        default:
            fprintf(stderr, "usage: fjedr-simavr --elf FILE --port PATH [--step-us N] [--noise-mv X] [--seed N]\n");
            return 2;
        }
    }
    if (!elf || !port_link || step_us == 0 || noise_mv < 0) {
        fprintf(stderr, "fjedr-simavr: --elf and --port are required; --step-us > 0; --noise-mv >= 0\n");
        return 2;
    }
    rng_state ^= (uint64_t)seed * 0xD1B54A32D192ED03ull;

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "fjedr-simavr: cannot read the firmware %s\n", elf);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "fjedr-simavr: simavr has no atmega328p\n");
        return 2;
    }
    avr_init(avr);
    avr->log = LOG_ERROR;
    avr_load_firmware(avr, &fw);
    avr->frequency = 16000000;
    avr->vcc = avr->avcc = avr->aref = 5000;
    avr->sleep = no_sleep;

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_output, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), on_xoff, NULL);

    adc_irq = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_OUT_TRIGGER), on_conversion, NULL);

    avr_irq_t *fault_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
    avr_raise_irq(fault_pin, 1);

    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);
    open_port();
    atexit(remove_port);

    const uint64_t step_cycles = (uint64_t)step_us * avr->frequency / 1000000u;
    const uint64_t pace_cycles = (uint64_t)PACE_US * avr->frequency / 1000000u;
    int started = 0;
    uint64_t step_end = avr->cycle;
    while (read_all(&analog, sizeof analog)) {
        if (!started) {
            clock_gettime(CLOCK_MONOTONIC, &start);
            start.tv_nsec -= (long)(avr->cycle * 1e9 / avr->frequency);   /* 0 at the first step */
            started = 1;
        }
        avr_raise_irq(fault_pin, analog.amplifier_fault ? 0 : 1);
        report_t r;
        memset(&r, 0, sizeof r);
        high[0] = high[1] = 0;
        /* steps end on a grid of step_cycles: a sleep's jump past one end shortens the next step,
         * so the chip's time and the plant's (the sum of the steps' cycles) never drift apart */
        uint64_t begin = avr->cycle, next_pace = begin + pace_cycles;
        step_end += step_cycles;
        int state = avr->state;
        while (avr->cycle < step_end) {
            if (avr->cycle >= next_pace) {
                pace();
                poll_port();
                next_pace += pace_cycles;
            }
            uint64_t before = avr->cycle;
            int was = avr->state;
            state = avr_run(avr);
            if (was == cpu_Running)     /* a SLEEP's call also jumps to the next event: 1 cycle */
                r.awake += (uint32_t)(state == cpu_Running ? avr->cycle - before : 1);
            account();
            if (state == cpu_Done || state == cpu_Crashed)
                break;
        }
        account();
        r.cycle = avr->cycle;
        r.step_cycles = (uint32_t)(avr->cycle - begin);
        r.forward_high = (uint32_t)llround(high[0]);
        r.reverse_high = (uint32_t)llround(high[1]);
        r.enabled = driver_enabled();
        r.state = (uint8_t)state;
        r.samples = samples_sent;
        r.sample_seq = sample_seq;
        r.seq_of = seq_of;
        write_all(&r, sizeof r);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "fjedr-simavr: the chip stopped (simavr state %d)\n", state);
            return 1;
        }
    }
    fprintf(stderr, "fjedr-simavr: stopped at %.3f s of chip time; at most %.0f us behind the wall clock; "
            "%lu byte(s) to a closed port\n", avr->cycle / (double)avr->frequency, behind_max_us, lost_output);
    return 0;
}
