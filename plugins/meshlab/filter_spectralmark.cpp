// MeshLab filter plugin over spectralmark's C ABI: "Watermark: embed" and "Watermark: detect".
//
// Both filters hand the current mesh's live vertices and triangles to the library as float
// records (MeshLab 2020.09 stores positions as float: MESHLAB_SCALAR=float) and, for embed,
// write the moved positions back into P() and nothing else: colours, quality, normals,
// texture coordinates, flags (selection) and every attribute stay as they were; MeshLab is
// told only the coordinates changed (postCondition MM_VERTCOORD). Normals are not recomputed
// on purpose: the displacement is below the mesh's own noise, and a normal the user loaded is
// an attribute like the others.
//
// Defaults as the command line's (docs/cli.md): with no method the library chooses
// (sm_embed_recommended, read back with only the key by sm_detect_any); naming a method
// embeds that one with 32 check bits in 64, 80 or 96 carriers (the CLI's carriers_for) and
// detection reads that method at those carrier counts.
#include "filter_spectralmark.h"

#include <spectralmark.h>

#include <cmath>
#include <thread>
#include <vector>

namespace {

const char *const kParamKey = "key";
const char *const kParamPayload = "payload";
const char *const kParamFormat = "payloadFormat";
const char *const kParamMethod = "method";
const char *const kParamStrength = "strength";

// The carrier counts key-only detection reads (SM_DETECT_ANY_MAX_PAYLOAD_BITS + check bits
// at most): the CLI's `carriers_for(bits, 32)` picks the smallest that holds payload + check.
const size_t kCarrierCounts[] = {64, 80, 96};

size_t carriers_for(size_t payload_bits)
{
	for (size_t m : kCarrierCounts)
		if (payload_bits + SM_DEFAULT_CHECK_BITS <= m)
			return m;
	return payload_bits + SM_DEFAULT_CHECK_BITS;
}

// The methods of the library's table (sm_method_info), in the CLI's order.
std::vector<SmMethodInfo> library_methods()
{
	std::vector<SmMethodInfo> out;
	for (size_t i = 0; i < sm_method_count(); ++i) {
		SmMethodInfo info;
		if (sm_method_info(i, &info) == SM_OK)
			out.push_back(info);
	}
	return out;
}

QString method_name(int32_t method)
{
	for (const SmMethodInfo &m : library_methods())
		if (m.method == method)
			return QString::fromUtf8(m.name);
	return QString("method %1").arg(method);
}

// The mesh as the C ABI takes it: live vertices (deleted ones skipped) as x, y, z floats and
// live triangles re-indexed onto them; `verts` maps each record back to its MeshLab vertex.
struct FlatMesh
{
	std::vector<float> positions;
	std::vector<uint32_t> indices;
	std::vector<CMeshO::VertexPointer> verts;
};

FlatMesh flatten(CMeshO &m)
{
	FlatMesh f;
	std::vector<int64_t> index(m.vert.size(), -1);
	f.positions.reserve(3 * size_t(m.vn));
	f.verts.reserve(size_t(m.vn));
	for (size_t i = 0; i < m.vert.size(); ++i) {
		CVertexO &v = m.vert[i];
		if (v.IsD())
			continue;
		index[i] = int64_t(f.verts.size());
		f.verts.push_back(&v);
		for (int k = 0; k < 3; ++k)
			f.positions.push_back(float(v.P()[k]));
	}
	f.indices.reserve(3 * size_t(m.fn));
	for (CFaceO &face : m.face) {
		if (face.IsD())
			continue;
		for (int k = 0; k < 3; ++k)
			f.indices.push_back(uint32_t(index[vcg::tri::Index(m, face.V(k))]));
	}
	return f;
}

// Payload text to bits, as the CLI reads --payload HEX (4 bits per digit, most significant
// first; an optional 0x) and --message TEXT (8 bits per UTF-8 byte, most significant first).
bool payload_bits(const QString &text, bool is_text, std::vector<uint8_t> &bits, QString &err)
{
	bits.clear();
	if (is_text) {
		for (unsigned char b : text.toUtf8())
			for (int k = 7; k >= 0; --k)
				bits.push_back((b >> k) & 1);
	} else {
		QString hex = text.trimmed();
		if (hex.startsWith("0x"))
			hex = hex.mid(2);
		for (QChar c : hex) {
			bool ok = false;
			int d = QString(c).toInt(&ok, 16);
			if (!ok) {
				err = QString("'%1' is not a hex digit (payload format: hex)").arg(c);
				return false;
			}
			for (int k = 3; k >= 0; --k)
				bits.push_back((d >> k) & 1);
		}
	}
	if (bits.empty()) {
		err = "empty payload: give a payload (hex digits, or text with payload format text)";
		return false;
	}
	return true;
}

QString bits_to_hex(const uint8_t *bits, size_t n)
{
	QString s;
	for (size_t i = 0; i < n; i += 4) {
		int d = 0;
		for (size_t k = 0; k < 4; ++k)
			d = (d << 1) | (i + k < n ? bits[i + k] : 0);
		s += QString::number(d, 16);
	}
	return s;
}

// The payload as text when it is whole bytes of printable ASCII (a --message payload).
QString bits_to_text(const uint8_t *bits, size_t n)
{
	if (n == 0 || n % 8 != 0)
		return QString();
	QByteArray bytes;
	for (size_t i = 0; i < n; i += 8) {
		int b = 0;
		for (size_t k = 0; k < 8; ++k)
			b = (b << 1) | bits[i + k];
		if (b < 0x20 || b > 0x7e)
			return QString();
		bytes.append(char(b));
	}
	return QString::fromLatin1(bytes);
}

// The library's progress reports to MeshLab's callback. The library may report from its
// worker threads; MeshLab's callback updates widgets, so it is only called from the thread
// that runs the filter (reports from other threads are dropped: the next one from the
// calling thread shows the progress). The callback returning false cancels the call.
struct Progress
{
	vcg::CallBackPos *cb;
	std::thread::id caller;
	const char *what;
};

extern "C" int progress_to_meshlab(void *user, const SmProgress *p)
{
	Progress *pr = static_cast<Progress *>(user);
	if (pr->cb == nullptr || std::this_thread::get_id() != pr->caller || p->total == 0)
		return 1;
	int percent = int(100.0 * double(p->done) / double(p->total));
	const char *stage = p->stage == SM_STAGE_SEGMENT ? "segmenting" : "patches";
	char text[96];
	std::snprintf(text, sizeof text, "%s: round %u: %s", pr->what, unsigned(p->round), stage);
	return pr->cb(percent, text) ? 1 : 0;
}

} // namespace

FilterSpectralMarkPlugin::FilterSpectralMarkPlugin()
{
	typeList << FP_EMBED << FP_DETECT;
	for (FilterIDType tt : types())
		actionList << new QAction(filterName(tt), this);
}

QString FilterSpectralMarkPlugin::pluginName() const
{
	return "FilterSpectralMark";
}

QString FilterSpectralMarkPlugin::filterName(FilterIDType filterId) const
{
	switch (filterId) {
	case FP_EMBED: return "Watermark: embed";
	case FP_DETECT: return "Watermark: detect";
	default: assert(0); return "";
	}
}

QString FilterSpectralMarkPlugin::filterInfo(FilterIDType filterId) const
{
	const QString lib = QString("<br><br>spectralmark %1 (C ABI).").arg(sm_version());
	switch (filterId) {
	case FP_EMBED:
		return "Embeds an invisible, robust watermark (a payload under a secret key) into the "
		       "current mesh by moving its vertices slightly. Only vertex positions change: "
		       "colours, quality, normals, texture coordinates and selection are kept. With "
		       "no method the library chooses the most robust one that carries the payload "
		       "on this mesh; the <i>Watermark: detect</i> filter (or <tt>spectralmark "
		       "detect</tt>) then reads it back with only the key." + lib;
	case FP_DETECT:
		return "Reads a watermark back blindly (without the original) with the secret key, and "
		       "reports in the log the verdict, the payload and the false-alarm probability "
		       "(the chance that a mesh without this key's mark is reported found). The mesh "
		       "is not changed." + lib;
	default: assert(0); return "Unknown Filter";
	}
}

MeshFilterInterface::FilterClass FilterSpectralMarkPlugin::getClass(QAction *a)
{
	// Embedding only moves vertices (MeshLab's "Smoothing, Fairing and Deformation" class);
	// detection measures (the "Quality Measure and Computations" class).
	return ID(a) == FP_EMBED ? MeshFilterInterface::Smoothing : MeshFilterInterface::Measure;
}

MeshFilterInterface::FILTER_ARITY FilterSpectralMarkPlugin::filterArity(QAction *) const
{
	return SINGLE_MESH;
}

int FilterSpectralMarkPlugin::getPreConditions(QAction *) const
{
	return MeshModel::MM_FACENUMBER;
}

int FilterSpectralMarkPlugin::postCondition(QAction *a) const
{
	return ID(a) == FP_EMBED ? int(MeshModel::MM_VERTCOORD) : int(MeshModel::MM_NONE);
}

void FilterSpectralMarkPlugin::initParameterSet(QAction *action, MeshModel &, RichParameterList &par)
{
	par.addParam(RichString(kParamKey, "", "Key",
		"The secret key (any text): detection needs the same key."));
	if (ID(action) == FP_EMBED) {
		par.addParam(RichString(kParamPayload, "", "Payload",
			"What to embed: hex digits (4 bits each, e.g. 5a17c0ffee20), or text with the "
			"payload format 'text' (8 bits per byte). Up to 64 bits are read back with only "
			"the key."));
		par.addParam(RichEnum(kParamFormat, 0, QStringList() << "hex" << "text", "Payload format",
			"How the payload is written: hex digits or text."));
	}
	QStringList methods;
	methods << "default (the library chooses)";
	for (const SmMethodInfo &m : library_methods())
		methods << QString::fromUtf8(m.name);
	par.addParam(RichEnum(kParamMethod, 0, methods, "Method",
		ID(action) == FP_EMBED
			? "Default: the library tries its methods in order of robustness and keeps the first "
			  "that carries the payload. Naming one embeds that one only (the same name is "
			  "then needed for detection with a strength)."
			: "Default: every method is read and the one that found the mark is reported. "
			  "Naming one reads that one only."));
	par.addParam(RichFloat(kParamStrength, 0.0f, "Strength",
		"0: the method's default. The spectral method's K (default 15) or the surface methods' "
		"margin over the object's size (default 3.3e-6 for surface-sync, 3.2e-5 for surface); "
		"the Cho methods have a fixed one. Setting it without a method uses surface-sync, the "
		"default, as the command line does."));
}

bool FilterSpectralMarkPlugin::fail(const QString &msg)
{
	errorMessage = msg;
	Log(GLLogStream::WARNING, "spectralmark: error: %s", qUtf8Printable(msg));
	return false;
}

bool FilterSpectralMarkPlugin::applyFilter(QAction *action, MeshDocument &md,
	const RichParameterList &par, vcg::CallBackPos *cb)
{
	MeshModel *mm = md.mm();
	if (mm == nullptr)
		return fail("no current mesh");
	switch (ID(action)) {
	case FP_EMBED: return embed(*mm, par, cb);
	case FP_DETECT: return detect(*mm, par, cb);
	default: assert(0); return false;
	}
}

namespace {

// The method the parameters name (index into library_methods() + 1; 0 = none), the
// default method, surface-sync, when only a strength is set (the CLI's Method::RECOMMENDED),
// or -1.
int32_t chosen_method(const RichParameterList &par)
{
	int choice = par.getEnum(kParamMethod);
	std::vector<SmMethodInfo> methods = library_methods();
	if (choice > 0 && size_t(choice) <= methods.size())
		return methods[size_t(choice) - 1].method;
	if (par.getFloat(kParamStrength) != 0.0f)
		return SM_METHOD_SURFACE_SYNC;
	return -1;
}

// A named method's parameters as the CLI builds them: the method at its defaults, 32 check
// bits, `bits` carriers, the strength where the method has one, Cho's bins >= bits.
bool named_params(int32_t method, size_t bits, float strength, SmParams &p, QString &err)
{
	if (sm_params_default(&p) != SM_OK) {
		err = "sm_params_default failed";
		return false;
	}
	p.method = method;
	p.bits = bits;
	p.check_bits = SM_DEFAULT_CHECK_BITS;
	if (strength != 0.0f) {
		if (method == SM_METHOD_SPECTRAL)
			p.strength = double(strength);
		else if (method == SM_METHOD_SURFACE)
			p.surface_margin = double(strength);
		else if (method == SM_METHOD_SURFACE_SYNC)
			p.sync_margin = double(strength);
	}
	if (p.cho_bins < bits)
		p.cho_bins = bits;
	return true;
}

} // namespace

bool FilterSpectralMarkPlugin::embed(MeshModel &mm, const RichParameterList &par, vcg::CallBackPos *cb)
{
	const QByteArray key = par.getString(kParamKey).toUtf8();
	if (key.isEmpty())
		return fail("the key is empty: give the secret key detection will need");
	std::vector<uint8_t> bits;
	QString err;
	if (!payload_bits(par.getString(kParamPayload), par.getEnum(kParamFormat) == 1, bits, err))
		return fail(err);

	CMeshO &m = mm.cm;
	FlatMesh f = flatten(m);
	std::vector<float> out(f.positions.size());
	const size_t nv = f.verts.size(), nt = f.indices.size() / 3;
	const uint8_t *k = reinterpret_cast<const uint8_t *>(key.constData());
	const size_t stride = 3 * sizeof(float);
	SmEmbedReport report;
	int32_t method = chosen_method(par);
	size_t carriers = 0;
	int status;
	if (cb)
		cb(0, "Watermark: embedding");
	if (method < 0) {
		// The library's defaults: no progress callback in this call (header), so MeshLab's
		// bar shows only the start and the end.
		status = sm_embed_recommended_f32(f.positions.data(), nv, stride, f.indices.data(), nt,
			k, size_t(key.size()), bits.data(), bits.size(), out.data(), &report, &method,
			&carriers, nullptr);
	} else {
		SmParams p;
		carriers = carriers_for(bits.size());
		if (!named_params(method, carriers, par.getFloat(kParamStrength), p, err))
			return fail(err);
		Progress pr{cb, std::this_thread::get_id(), "Watermark: embed"};
		p.progress = progress_to_meshlab;
		p.progress_user_data = &pr;
		status = sm_embed_f32(f.positions.data(), nv, stride, f.indices.data(), nt, k,
			size_t(key.size()), bits.data(), bits.size(), &p, out.data(), &report);
	}
	if (status != SM_OK)
		return fail(QString("embedding failed, mesh unchanged: %1 (status %2)")
			.arg(sm_status_message(status)).arg(status));

	// Everything was computed before this point: the mesh changes only on success.
	for (size_t i = 0; i < nv; ++i)
		for (int c = 0; c < 3; ++c)
			f.verts[i]->P()[c] = Scalarm(out[3 * i + size_t(c)]);
	vcg::tri::UpdateBounding<CMeshO>::Box(m);
	if (cb)
		cb(100, "Watermark: embedded");

	Log("spectralmark embed: method %s, %zu payload bits in %zu carriers (%zu check bits)",
		qUtf8Printable(method_name(method)), bits.size(), carriers, size_t(SM_DEFAULT_CHECK_BITS));
	Log("spectralmark embed: payload %s", qUtf8Printable(bits_to_hex(bits.data(), bits.size())));
	Log("spectralmark embed: positions of %zu vertices written, %zu rounds, min margin %.3f",
		nv, report.iterations, report.min_margin);
	return true;
}

bool FilterSpectralMarkPlugin::detect(MeshModel &mm, const RichParameterList &par, vcg::CallBackPos *cb)
{
	const QByteArray key = par.getString(kParamKey).toUtf8();
	if (key.isEmpty())
		return fail("the key is empty: give the key the mark was embedded with");
	FlatMesh f = flatten(mm.cm);
	const size_t nv = f.verts.size(), nt = f.indices.size() / 3;
	const uint8_t *k = reinterpret_cast<const uint8_t *>(key.constData());
	const size_t stride = 3 * sizeof(float);
	int32_t method = chosen_method(par);
	std::vector<uint8_t> bits(128, 0);
	SmDetection d;
	size_t readings = 0;
	int status = SM_OK;
	if (cb)
		cb(0, "Watermark: detecting");
	if (method < 0) {
		status = sm_detect_any_f32(f.positions.data(), nv, stride, f.indices.data(), nt, k,
			size_t(key.size()), bits.size(), bits.data(), &d, &method, &readings);
	} else {
		// A named method: read it at each carrier count the CLI's defaults use, first found
		// wins. p_false below is that reading's; the readings tried are counted in the log.
		Progress pr{cb, std::this_thread::get_id(), "Watermark: detect"};
		for (size_t m : kCarrierCounts) {
			SmParams p;
			QString err;
			if (!named_params(method, m, par.getFloat(kParamStrength), p, err))
				return fail(err);
			p.progress = progress_to_meshlab;
			p.progress_user_data = &pr;
			SmDetection dm;
			std::vector<uint8_t> bm(m, 0);
			int s = sm_detect_verdict_f32(f.positions.data(), nv, stride, f.indices.data(), nt,
				k, size_t(key.size()), &p, m, bm.data(), nullptr, &dm);
			if (s != SM_OK) {
				// A mesh too small for more carriers: keep the earlier reading, if any.
				if (readings == 0)
					status = s;
				break;
			}
			++readings;
			d = dm;
			std::copy(bm.begin(), bm.end(), bits.begin());
			if (dm.verdict == SM_VERDICT_FOUND)
				break;
		}
	}
	if (status != SM_OK)
		return fail(QString("detection failed: %1 (status %2)")
			.arg(sm_status_message(status)).arg(status));
	if (cb)
		cb(100, "Watermark: detected");

	const QString hex = bits_to_hex(bits.data(), d.payload_bits);
	if (d.verdict == SM_VERDICT_FOUND) {
		Log("spectralmark detect: watermark found: this key's mark, method %s, %zu payload bits",
			qUtf8Printable(method_name(method)), d.payload_bits);
		Log("spectralmark detect: payload %s", qUtf8Printable(hex));
		const QString text = bits_to_text(bits.data(), d.payload_bits);
		if (!text.isEmpty())
			Log("spectralmark detect: payload as text \"%s\"", qUtf8Printable(text));
	} else {
		Log("spectralmark detect: no watermark of this key found");
		Log("spectralmark detect: best guess (unreliable) %s", qUtf8Printable(hex));
	}
	Log("spectralmark detect: p_false %.2g (%zu readings tried, each verified by a %zu-bit check value)",
		d.p_false, readings, size_t(SM_DEFAULT_CHECK_BITS));
	Log("spectralmark detect: score %.3f, p_score %.2g, min margin %.3f", d.score, d.p_score,
		d.min_margin);
	return true;
}

MESHLAB_PLUGIN_NAME_EXPORTER(FilterSpectralMarkPlugin)
