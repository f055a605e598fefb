/* The contract between the C runtime and its Python half, written once.
 *
 * resources/bootstrap.py defines instantiate(resources, instance_name, guid,
 * model_identifier, logging_on, visible), all str but the two ints, which returns one
 * Adapter (pncw_cosim/fmu/native.py) per FMU instance. The C side then calls only the
 * Adapter's methods below, each with a tuple of positional arguments, and reads its
 * attributes. tests/test_runtime_contract.py checks native.py against this file.
 *
 * Every method returns an fmi2Status code, LOG_PENDING added while messages wait for
 * take_log, or a tuple (status, value) where the table says so; none raises (a Python
 * exception would become fmi2Error with its message logged). Arrays are memoryviews of the
 * host's own buffers: references as unsigned 32-bit ints, reals as doubles, integers and
 * booleans as C ints; a writable view for the results of a get.
 *
 * The per-step path (docs/fmus.md, "Runtimes"): each instance owns buffers the Adapter gets
 * as writable views once, through attach: the Real values by value reference, the control
 * words below and the last successful time. fmi2GetReal and fmi2SetReal of Real variables
 * are served there in C, without the GIL, checked against real_table (the Adapter's, read
 * once); a set C cannot accept (a parameter, a value out of range, a mode that refuses it,
 * an unknown reference) and a get of outputs not valid go to Python (set_real, get_real,
 * outputs), which give the status and message. fmi2DoStep makes the clock and sequence
 * checks in C (W_STEP) and calls advance, or steps alone a model that holds no state; any
 * check failing goes to do_step, which refuses with its message. The Adapter reads the
 * inputs and the clock from the buffers before each of its calls when W_CHANGED is set, and
 * writes everything there after each call that may have changed it.
 */
#ifndef PNCW_CONTRACT_H
#define PNCW_CONTRACT_H

#define PNCW_LOG_PENDING           0x100 /* added to a status while take_log has messages */
#define PNCW_INSTANTIATE_ARGUMENTS 6     /* bootstrap.instantiate's parameters */

/* X(id, method name, parameter count, "the arguments", "what it returns") */
#define PNCW_ADAPTER_METHODS(X)                                                                   \
    X(M_SET_DEBUG_LOGGING, "set_debug_logging", 2, "(logging_on: int, categories: list[str])",    \
      "status")                                                                                   \
    X(M_SETUP_EXPERIMENT, "setup_experiment", 5,                                                  \
      "(tolerance_defined: int, tolerance: float, start: float, stop_defined: int, "              \
      "stop: float)",                                                                             \
      "status")                                                                                   \
    X(M_ENTER_INIT, "enter_initialization_mode", 0, "()", "status")                               \
    X(M_EXIT_INIT, "exit_initialization_mode", 0, "()", "status")                                 \
    X(M_TERMINATE, "terminate", 0, "()", "status")                                                \
    X(M_RESET, "reset", 0, "()", "status")                                                        \
    X(M_GET_INTEGER, "get_integer", 2, "(vrs: view of uint32, out: writable view of int)",        \
      "status")                                                                                   \
    X(M_GET_BOOLEAN, "get_boolean", 2, "(vrs: view of uint32, out: writable view of int)",        \
      "status")                                                                                   \
    X(M_GET_STRING, "get_string", 1, "(vrs: view of uint32)",                                     \
      "status; the UTF-8 bytes of each value in the attribute strings")                           \
    X(M_SET_INTEGER, "set_integer", 2, "(vrs: view of uint32, values: view of int)", "status")    \
    X(M_SET_BOOLEAN, "set_boolean", 2, "(vrs: view of uint32, values: view of int)", "status")    \
    X(M_SET_STRING, "set_string", 2, "(vrs: view of uint32, values: list[str])", "status")        \
    X(M_DO_STEP, "do_step", 3, "(time: float, step: float, no_set_prior: int)", "status")         \
    X(M_GET_STATE, "get_state", 0, "()", "(status, key: int)")                                    \
    X(M_UPDATE_STATE, "update_state", 1, "(key: int)", "status")                                  \
    X(M_SET_STATE, "set_state", 1, "(key: int)", "status")                                        \
    X(M_FREE_STATE, "free_state", 1, "(key: int)", "status")                                      \
    X(M_SERIALIZE_STATE, "serialize_state", 1, "(key: int)", "(status, data: bytes)")             \
    X(M_DESERIALIZE_STATE, "deserialize_state", 1, "(data: bytes)", "(status, key: int)")         \
    X(M_REAL_STATUS, "real_status", 1, "(kind: int)", "(status, time: float)")                    \
    X(M_TAKE_LOG, "take_log", 0, "()", "list of (status: int, category: str, text: str)")         \
    X(M_ATTACH, "attach", 3,                                                                      \
      "(reals: writable view of double, words: writable view of int64, "                          \
      "last_time: writable view of double)",                                                      \
      "status")                                                                                   \
    X(M_ADVANCE, "advance", 2, "(steps: int, end: float)", "status")                              \
    X(M_OUTPUTS, "outputs", 0, "()", "status")                                                    \
    X(M_GET_REAL, "get_real", 2, "(vrs: view of uint32, out: writable view of double)", "status") \
    X(M_SET_REAL, "set_real", 2, "(vrs: view of uint32, values: view of double)", "status")       \
    X(M_FREE_INSTANCE, "free_instance", 0, "()", "status")

/* X(attribute name, "what it holds"): read once after instantiate, and after get_string */
#define PNCW_ADAPTER_ATTRIBUTES(X)                                                     \
    X("n_variables", "int: the FMU's variable count (a larger nvr is refused in C)")   \
    X("real_table", "bytes: per value reference 0 .. n_variables - 1 a PncwRealEntry") \
    X("strings", "list[bytes]: get_string's results")

/* One variable of real_table: native byte order, no padding (struct format "=iidd"). */
#define PNCW_REAL_ENTRY_FORMAT "=iidd"
enum { PNCW_NOT_REAL, PNCW_REAL_PARAMETER, PNCW_REAL_INPUT, PNCW_REAL_OUTPUT };
typedef struct {
    int kind;      /* PNCW_NOT_REAL ... PNCW_REAL_OUTPUT */
    int set_modes; /* bit m set: C accepts a set in mode m (W_MODE) within [minimum, maximum] */
    double minimum, maximum;
} PncwRealEntry;

/* X(id, "what it holds"): the control words (int64) an instance shares with its Adapter */
#define PNCW_CONTROL_WORDS(X)                                                                 \
    X(W_MODE, "the slave's mode: 0 instantiated, 1 initialization, 2 stepping, 3 terminated") \
    X(W_TICKS, "the FMU's clock in 1 us ticks")                                               \
    X(W_OUTPUTS_VALID, "1 while the buffered Real outputs are the slave's for its time and "  \
                       "inputs (C clears it when it sets an input or steps)")                 \
    X(W_CHANGED, "1 after C set an input or stepped: the Adapter reads inputs and clock")     \
    X(W_STEP, "0: every doStep to do_step; 1: C checks, then advance; 2: C checks and steps " \
              "alone (the model holds no state: only the clock moves)")

#define PNCW_METHOD_ID(id, name, n, args, returns) id,
enum { PNCW_ADAPTER_METHODS(PNCW_METHOD_ID) M_COUNT };
#undef PNCW_METHOD_ID

#define PNCW_WORD_ID(id, what) id,
enum { PNCW_CONTROL_WORDS(PNCW_WORD_ID) W_COUNT };
#undef PNCW_WORD_ID

#endif
