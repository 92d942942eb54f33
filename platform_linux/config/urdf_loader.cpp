#include "config/urdf_loader.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <vector>

#ifdef CAMTRACK_HAVE_URDF
#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>
#endif

namespace camtrack::config {

#ifdef CAMTRACK_HAVE_URDF
namespace {

/// Collects urdfdom's console_bridge messages while it is installed, so that
/// they end up in our error message rather than on stderr.
class CapturedLog : public console_bridge::OutputHandler {
  public:
    CapturedLog() { console_bridge::useOutputHandler(this); }
    ~CapturedLog() override { console_bridge::restorePreviousOutputHandler(); }
    CapturedLog(const CapturedLog&) = delete;
    CapturedLog& operator=(const CapturedLog&) = delete;

    void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
        if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) lines.push_back(text);
    }
    std::vector<std::string> lines;
};

Mat3 quat_matrix(const urdf::Rotation& q) {
    double x = q.x, y = q.y, z = q.z, w = q.w;
    const double n = std::sqrt(x * x + y * y + z * z + w * w);
    if (!(n > 0.0) || !std::isfinite(n)) return Mat3::Constant(std::nan(""));
    x /= n, y /= n, z /= n, w /= n;
    Mat3 R;
    R << 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), 2 * (x * y + z * w),
        1 - 2 * (x * x + z * z), 2 * (y * z - x * w), 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y);
    return R;
}

Pose to_pose(const urdf::Pose& p) {
    Pose out;
    out.R = quat_matrix(p.rotation);
    out.t = Vec3(p.position.x, p.position.y, p.position.z);
    return out;
}

Pose compose(const Pose& a, const Pose& b) {
    Pose c;
    c.R = a.R * b.R;
    c.t = a.t + a.R * b.t;
    return c;
}

const char* type_name(int type) {
    switch (type) {
        case urdf::Joint::REVOLUTE: return "revolute";
        case urdf::Joint::CONTINUOUS: return "continuous";
        case urdf::Joint::PRISMATIC: return "prismatic";
        case urdf::Joint::FLOATING: return "floating";
        case urdf::Joint::PLANAR: return "planar";
        case urdf::Joint::FIXED: return "fixed";
        default: return "unknown";
    }
}

std::string fmt(double v) {
    std::ostringstream s;
    s.precision(12);
    s << v;
    return s.str();
}

std::string join(const std::vector<std::string>& v, const char* sep) {
    std::string o;
    for (std::size_t i = 0; i < v.size(); ++i) {
        if (i) o += sep;
        o += v[i];
    }
    return o;
}

std::string link_list(const urdf::ModelInterface& m) {
    std::vector<urdf::LinkSharedPtr> links;
    m.getLinks(links);
    std::vector<std::string> names;
    for (const auto& l : links) names.push_back("'" + l->name + "'");
    return join(names, ", ");
}

/// The <limit> element of joint `name` under the document's <robot> (nullptr if none).
const TiXmlElement* limit_element(const TiXmlDocument& doc, const std::string& name) {
    const TiXmlElement* robot = doc.RootElement();
    if (!robot) return nullptr;
    for (const TiXmlElement* e = robot->FirstChildElement("joint"); e; e = e->NextSiblingElement("joint")) {
        const char* n = e->Attribute("name");
        if (n && name == n) return e->FirstChildElement("limit");
    }
    return nullptr;
}

}  // namespace
#endif

std::string range_note(int index, const std::string& name, const JointSpec& joint, const JointRange& range) {
    char b[96];
    std::snprintf(b, sizeof b, "[%.10g, %.10g] rad", joint.lower, joint.upper);
    std::string s = "joint " + std::to_string(index + 1) + " '" + name + "'" +
                    (range.continuous ? " (continuous)" : "") + ": position range " + b;
    switch (range.source) {
        case RangeSource::Model:
            s += range.continuous ? ", the lower and upper of its URDF <limit>" : ", its model's limits";
            break;
        case RangeSource::Protocol:
            s += ", the drive protocol's position range (its URDF <limit> gives no lower/upper)";
            break;
        case RangeSource::Config: s += ", robot.position_limits of the configuration"; break;
    }
    return s;
}

Pose default_camera_mount() {
    Pose p;
    p.t = Vec3(0.0, 0.0, 0.10);
    p.R = Mat3::Identity();
    return p;
}

Vec3 rpy_from_matrix(const Mat3& R) {
    // R = Rz(y) Ry(p) Rx(r).  y from the first column; then M = Rz(-y) R is
    // Ry(p) Rx(r) up to rounding (also where cos p ~ 0 and y is arbitrary),
    // and p, r follow from well-conditioned entries of M.
    const double y = std::atan2(R(1, 0), R(0, 0));
    const double cy = std::cos(y), sy = std::sin(y);
    Mat3 Rzt;
    Rzt << cy, sy, 0, -sy, cy, 0, 0, 0, 1;
    const Mat3 M = Rzt * R;
    const double p = std::atan2(-M(2, 0), M(0, 0));
    const double r = std::atan2(-M(1, 2), M(1, 1));
    return Vec3(r, p, y);
}

#ifdef CAMTRACK_HAVE_URDF

/// True if `xml`, without its comments and processing instructions, ends with
/// </robot> (white space allowed inside the tag and after it).  Scanned by hand:
/// GCC 12's std::regex trips -Wmaybe-uninitialized in the sanitizer build.
static bool ends_with_root(const std::string& xml) {
    std::string rest;
    rest.reserve(xml.size());
    for (std::size_t i = 0; i < xml.size();) {
        if (xml.compare(i, 4, "<!--") == 0) {
            const std::size_t e = xml.find("-->", i + 4);
            if (e == std::string::npos) return false;
            i = e + 3;
        } else if (xml.compare(i, 2, "<?") == 0) {
            const std::size_t e = xml.find("?>", i + 2);
            if (e == std::string::npos) return false;
            i = e + 2;
        } else {
            rest += xml[i++];
        }
    }
    const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; };
    std::size_t end = rest.size();
    while (end > 0 && space(rest[end - 1])) --end;
    if (end == 0 || rest[end - 1] != '>') return false;
    std::size_t k = end - 1;
    while (k > 0 && space(rest[k - 1])) --k;
    return k >= 7 && rest.compare(k - 7, 7, "</robot") == 0;
}

bool load_urdf_string(const std::string& xml, const std::string& source_name, const std::string& base_link,
                      const std::string& tip_link, RobotSpec& out, std::string& error, JointNames* names,
                      JointRanges* ranges) {
    std::vector<std::string> errs;
    auto fail = [&]() {
        for (auto& e : errs) e = source_name + ": " + e;
        error = join(errs, "\n");
        return false;
    };
    const bool looks_xacro = xml.find("<xacro:") != std::string::npos;
    const char* xacro_hint = " (the file contains <xacro:...> elements: expand it with xacro first)";

    // one well-formed document: urdfdom takes the first <robot> it finds and
    // ignores a second one and any text after </robot>
    TiXmlDocument doc;  // also read below: which attributes a continuous joint's <limit> has
    doc.Parse(xml.c_str());
    {
        if (!doc.Error()) {
            int roots = 0;
            for (const TiXmlNode* n = doc.FirstChild(); n; n = n->NextSibling())
                if (n->Type() == TiXmlNode::TINYXML_ELEMENT) ++roots;
            if (roots != 1) {
                errs.push_back("not one URDF document: " + std::to_string(roots) +
                               " top-level elements (a URDF file holds exactly one <robot>)");
                return fail();
            }
            // what is left without comments and processing instructions must end with the root
            if (!ends_with_root(xml)) {
                errs.push_back("not one URDF document: text after </robot> (or no </robot> at the end)");
                return fail();
            }
        }
    }
    urdf::ModelInterfaceSharedPtr model;
    std::vector<std::string> parser_log;
    {
        CapturedLog log;
        try {
            model = urdf::parseURDF(xml);
        } catch (const std::exception& e) {
            log.lines.push_back(e.what());
            model.reset();
        }
        parser_log = log.lines;
    }
    if (!model) {
        // urdfdom drops TinyXML's position of an XML syntax error: TinyXML has it
        if (doc.Error()) {
            for (auto it = parser_log.begin(); it != parser_log.end();)
                it = (*it == doc.ErrorDesc()) ? parser_log.erase(it) : it + 1;
            parser_log.insert(parser_log.begin(), "XML error at line " + std::to_string(doc.ErrorRow()) + ", column " +
                                                      std::to_string(doc.ErrorCol()) + ": " + doc.ErrorDesc());
        }
        std::string msg = "not a valid URDF";
        if (looks_xacro) msg += xacro_hint;
        msg += parser_log.empty() ? std::string() : ": " + join(parser_log, "; ");
        errs.push_back(msg);
        return fail();
    }
    if (base_link.empty()) errs.push_back("no base link given");
    if (tip_link.empty()) errs.push_back("no tip link given");
    if (!errs.empty()) return fail();
    const urdf::LinkConstSharedPtr base = model->getLink(base_link);
    const urdf::LinkConstSharedPtr tip = model->getLink(tip_link);
    if (!base) errs.push_back("base link '" + base_link + "' not found (links: " + link_list(*model) + ")");
    if (!tip) errs.push_back("tip link '" + tip_link + "' not found (links: " + link_list(*model) + ")");
    if (!errs.empty()) return fail();
    if (base_link == tip_link) {
        errs.push_back("base link and tip link are both '" + base_link + "'");
        return fail();
    }

    // tip -> base through parent joints
    std::vector<urdf::JointConstSharedPtr> chain;
    {
        std::string link = tip_link;
        while (link != base_link) {
            const urdf::LinkConstSharedPtr l = model->getLink(link);
            if (!l || !l->parent_joint) {
                errs.push_back("tip link '" + tip_link + "' is not below base link '" + base_link +
                               "': going up from '" + tip_link + "' ends at the root '" + link + "' without passing '" +
                               base_link + "'");
                return fail();
            }
            chain.push_back(l->parent_joint);
            link = l->parent_joint->parent_link_name;
        }
    }

    RobotSpec spec = kr16_spec();  // every field is overwritten below
    JointNames jn;
    JointRanges jr;
    std::vector<std::string> movable;
    Pose pending;  // fixed transforms since the last revolute joint (or the base)
    bool seen_movable = false;
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
        const urdf::Joint& j = **it;
        const std::string where = "joint '" + j.name + "'";
        const Pose origin = to_pose(j.parent_to_joint_origin_transform);
        if (!origin.R.allFinite() || !origin.t.allFinite()) {
            errs.push_back(where + ": origin is not finite");
            continue;
        }
        if (j.type == urdf::Joint::FIXED) {
            pending = compose(pending, origin);
            continue;
        }
        if (j.type != urdf::Joint::REVOLUTE && j.type != urdf::Joint::CONTINUOUS) {
            errs.push_back(where + ": " + type_name(j.type) +
                           " joints are not supported on the chain (camtrack drives 6 revolute or continuous joints)");
            movable.push_back(j.name);
            continue;
        }
        movable.push_back(j.name);
        const std::size_t idx = movable.size() - 1;
        const bool continuous = j.type == urdf::Joint::CONTINUOUS;
        bool ok = true;
        if (j.mimic) {
            errs.push_back(where + ": mimic joints are not supported on the chain (each joint needs its own drive)");
            ok = false;
        }
        const Vec3 axis(j.axis.x, j.axis.y, j.axis.z);
        if (!axis.allFinite() || !(axis.norm() > 1e-9)) {
            errs.push_back(where + ": axis (" + fmt(axis.x()) + " " + fmt(axis.y()) + " " + fmt(axis.z()) +
                           ") has zero length");
            ok = false;
        }
        if (!j.limits) {
            errs.push_back(where + (continuous ? ": continuous joint without <limit> (camtrack needs its "
                                                 "velocity limit: <limit velocity=... effort=.../>)"
                                               : ": revolute joint without <limit>"));
            continue;
        }
        double lo = j.limits->lower, hi = j.limits->upper;
        const double v = j.limits->velocity;
        RangeSource source = RangeSource::Model;
        if (continuous) {
            // urdfdom reads an absent lower/upper as 0: look at the attributes themselves
            const TiXmlElement* lim = limit_element(doc, j.name);
            const bool has_lo = lim && lim->Attribute("lower"), has_hi = lim && lim->Attribute("upper");
            if (has_lo != has_hi) {
                errs.push_back(where + ": continuous joint whose <limit> gives " +
                               (has_lo ? "lower but no upper" : "upper but no lower") +
                               ": give both (its position range) or neither (the drive protocol's range [" +
                               fmt(kProtocolPositionMin) + ", " + fmt(kProtocolPositionMax) + "] rad)");
                ok = false;
            } else if (!has_lo) {
                lo = kProtocolPositionMin;
                hi = kProtocolPositionMax;
                source = RangeSource::Protocol;
            }
        }
        if (ok && (!std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi))) {
            errs.push_back(where + ": position limits need finite lower < upper, got lower=" + fmt(lo) +
                           " upper=" + fmt(hi) + " rad");
            ok = false;
        }
        if (!std::isfinite(v) || !(v > 0.0)) {
            errs.push_back(where + ": velocity limit must be > 0 rad/s, got " + fmt(v));
            ok = false;
        }
        if (!ok || idx >= static_cast<std::size_t>(kJoints)) continue;

        JointSpec& js = spec.joints[idx];
        Pose o = origin;
        if (!seen_movable) {
            spec.base = pending;
        } else {
            o = compose(pending, origin);
        }
        seen_movable = true;
        pending = Pose{};
        js.xyz = o.t;
        js.rpy = rpy_from_matrix(o.R);
        js.axis = axis;
        js.lower = lo;
        js.upper = hi;
        js.velocity = v;
        js.acceleration = kDefaultAccelPerVelocity * v;
        jn[idx] = j.name;
        jr[idx] = JointRange{continuous, source};
    }
    if (movable.size() != static_cast<std::size_t>(kJoints)) {
        std::vector<std::string> q;
        for (const auto& n : movable) q.push_back("'" + n + "'");
        errs.push_back("the chain '" + base_link + "' -> '" + tip_link + "' has " + std::to_string(movable.size()) +
                       " movable joints" + (q.empty() ? std::string() : " (" + join(q, ", ") + ")") +
                       ", camtrack needs exactly 6 revolute or continuous joints");
    }
    if (!errs.empty()) return fail();
    spec.flange = pending;
    spec.camera = default_camera_mount();

    RobotModel m;
    int bad = -1;
    const ModelError me = build_model(spec, m, &bad);
    if (me != ModelError::Ok) {
        errs.push_back((bad >= 0 ? "joint '" + jn[static_cast<std::size_t>(bad)] + "': " : std::string("chain: ")) +
                       to_string(me));
        return fail();
    }
    out = spec;
    if (names) *names = jn;
    if (ranges) *ranges = jr;
    return true;
}

#else

bool load_urdf_string(const std::string&, const std::string& source_name, const std::string&, const std::string&,
                      RobotSpec&, std::string& error, JointNames*, JointRanges*) {
    error = source_name +
            ": this build of camtrack has no URDF support (built without urdfdom, "
            "CAMTRACK_CONFIG_URDF=OFF)";
    return false;
}

#endif  // CAMTRACK_HAVE_URDF

bool load_urdf(const std::string& path, const std::string& base_link, const std::string& tip_link, RobotSpec& out,
               std::string& error, JointNames* names, JointRanges* ranges) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) {
        error = path + ": cannot open URDF file: " + std::strerror(errno);
        return false;
    }
    if (!S_ISREG(st.st_mode)) {
        error = path + ": cannot open URDF file: not a regular file";
        return false;
    }
    std::ifstream f(path, std::ios::binary);
    if (!f) {
        error = path + ": cannot open URDF file: " + std::strerror(errno);
        return false;
    }
    std::ostringstream ss;
    ss << f.rdbuf();
    if (f.bad()) {
        error = path + ": cannot read URDF file";
        return false;
    }
    return load_urdf_string(ss.str(), path, base_link, tip_link, out, error, names, ranges);
}

}  // namespace camtrack::config
